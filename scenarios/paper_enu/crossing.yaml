# Table 3, crossing encounter (Fig. 16) under the alternative reading of the paper's frame:
# table positions (x, y) as (east, north) and courses counterclockwise from east
# (the mathematical convention), converted here to usvlab's NED frame:
# [north, east] = [y, x], course = pi/2 - theta. This mirrors the scene of
# scenarios/paper/crossing.yaml; see the README, 'Reproducing the paper'.
name: crossing_enu
description: "Table 3, crossing encounter (Fig. 16), ENU reading of the paper's frame"
duration: 100.0
dt: 0.1
d_min: 20.0
own_ship:
  position: [100.0, -100.0]   # [north, east] m  (paper: [-100.0, 100.0])
  heading: 1.570796326795   # rad clockwise from north (paper: 0.000000 rad from east)
  speed: 4.0
  length: 8.0
  waypoints: [[100.0, -100.0], [100.0, 100.0]]
obstacles:
  - name: OV
    position: [50.0, 50.0]   # paper: [50.0, 50.0]
    heading: -0.785398163397   # paper: 2.356194 rad from east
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
  snapshot_times: [0.0, 10.0, 20.0, 30.0, 45.0]
