# Random encounters around the paper's head-on route: 1-3 obstacles on collision
# courses from every direction. Run with: usvlab montecarlo scenarios/montecarlo/random_encounters.yaml
name: random_encounters
base: paper/head_on          # own ship, route, components and Table 2 parameters
runs: 200
seed: 2026
policies: [pvo, vo, sbg_srf, none]
# goal reached = the last waypoint reached or passed: detours of rule-8 size on this short route often
# rejoin the line beyond the 10 m acceptance circle of eq. (18)
overrides: [engine.stop_at_goal=true, components.guidance.params.switch_on_passing=true]
obstacles:
  count: [1, 3]
  speed: [1.0, 5.0]               # m/s
  time_to_encounter: [20.0, 40.0] # s
  miss_distance: 10.0             # m
  course_relative_deg: [-180.0, 180.0]
  length: 8.0
  min_start_distance: 60.0        # m
