# The crossing encounter of Table 3 with pure path following (no avoidance):
# the reference case that shows the collision the policies must prevent.
name: crossing
duration: 100.0          # s of simulated time
dt: 0.1                  # s, sampling period T
d_min: 20.0              # m, safe distance (eqs. 2, 5-6): the evaluation's (and any policy's)
own_ship:
  position: [-100.0, 100.0]   # [north, east] m
  heading: 0.0                 # rad, clockwise from north
  speed: 4.0                  # m/s surge
  length: 8.0                 # m
  waypoints: [[-100.0, 100.0], [100.0, 100.0]]
obstacles:
  - name: OV
    position: [50.0, 50.0]
    heading: 2.35619449        # 0.75 pi
    speed: 3.0
    length: 8.0
components:
  plant:      {kind: fossen3dof}
  traffic:    {kind: constant_velocity}
  guidance:   {kind: los, params: {lookahead: 40.0, acceptance_radius: 10.0}}
  avoidance:  {kind: none}
  controller: {kind: pd}
