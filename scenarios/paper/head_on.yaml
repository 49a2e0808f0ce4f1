# Table 3, head-on encounter (Fig. 14) of Wang, Du & Tao, "A dynamic collision avoidance solution scheme of
# unmanned surface vessels based on proactive velocity obstacle and set-based guidance".
# Positions (x, y) of the paper's tables are read as (north, east) m, courses as
# clockwise from north (see docs/conventions.md). The stack is the paper's:
# Fossen USV (Table 1), LOS, PD controller and the Table 2 design parameters.
name: head_on
description: "Table 3, head-on encounter (Fig. 14)"
duration: 100.0
dt: 0.1                       # s, sampling period T (Table 2)
d_min: 20.0                   # m, safe distance (Table 2; eqs. 2, 5-6): the policy and the evaluation take it
own_ship:                     # USV, Table 3
  position: [-100.0, 100.0]   # [north, east] m
  heading: 0.0                 # rad, clockwise from north
  speed: 4.0                  # m/s
  length: 8.0                 # m (usvlab assumption, see README)
  waypoints: [[-100.0, 100.0], [100.0, 100.0]]
obstacles:
  - name: OV                # course -pi rad
    position: [100.0, 100.0]
    heading: -3.141592653589793
    speed: 3.0
    length: 8.0
components:
  plant:      {kind: fossen3dof}          # Table 1
  traffic:    {kind: constant_velocity}   # eq. (13)
  guidance:   {kind: los, params: {lookahead: 40.0, acceptance_radius: 10.0}}   # Table 2
  avoidance:                              # PVO with the Table 2 design parameters
    kind: pvo
    params: {t_max: 50.0, own_domain_radius: 8.0, speed_min: 0.0, speed_max: 8.0,
             course_window: 1.57, alpha: 8.0, beta: 4.0, gamma: 20.0}
  controller: {kind: pd, params: {K_pu: 0.1, K_ppsi: 5.0, K_dpsi: 1.0}}        # Table 2
evaluation:
  snapshot_times: [0.0, 15.0, 25.0, 35.0, 50.0]
