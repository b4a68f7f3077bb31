# The flight loop's safety rules (tests/groundctl/test_controller_guard.py): an announced storm wall across
# both drones' corridors with a gap at y >= 7, 3 steps of notice; the planner process is killed at launch, so
# the closure replan comes late and the drones must be held short of the wall, then resumed.
name: storm_wall
description: a storm wall with a gap, announced with short notice
grid:
  size: [14, 10, 3]
  frame: {origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: 408.0, cell_m: 10.0, cell_up_m: 5.0}
stations: [[3, 9, 1]]
safe_zones: [[10, 9, 1]]
wind: {model: calm}
fuel: {capacity: 60, refuel: 10}
separation: 0
fleet:
  drones:
    - {id: a, start: [1, 2, 1], goal: [12, 2, 1]}
    - {id: b, start: [12, 4, 1], goal: [1, 4, 1]}
events:
  - {type: storm, step: 6, notice_steps: 3, to_step: 40, boxes: [{min: [6, 0, 0], max: [7, 6, 2]}]}
run: {step_s: 1.0, rate: 10.0, horizon: 60, objective: fuel, lead_steps: 2, seed: 1}
