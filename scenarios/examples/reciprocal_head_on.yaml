# The head-on encounter of Table 3 with an obstacle that avoids too: both vessels
# run PVO (the paper's future work). Compare: usvlab compare scenarios/examples/reciprocal_head_on.yaml
name: reciprocal_head_on
description: "Table 3 head-on, the OV running the same PVO stack"
duration: 100.0
dt: 0.1
d_min: 20.0     # m, safe distance: both vessels' PVO and the evaluation take it
own_ship:
  position: [-100.0, 100.0]
  heading: 0.0
  speed: 4.0
  waypoints: [[-100.0, 100.0], [100.0, 100.0]]
obstacles:
  - name: OV
    position: [100.0, 100.0]
    heading: -3.141592653589793
    speed: 3.0
    waypoints: [[100.0, 100.0], [-300.0, 100.0]]
components:
  traffic:
    kind: reactive
    params:
      avoidance: {kind: pvo}
  avoidance: {kind: pvo}
evaluation:
  snapshot_times: [0.0, 10.0, 20.0, 30.0, 45.0]
