# A small mission that uses every feature of the schema (docs/missions.md).
name: small
description: every feature on an 8x8x4 grid
grid:
  size: [8, 8, 4]
  frame: {origin_lat_deg: 47.0, origin_lon_deg: 8.0, origin_alt_m: 400.0, cell_m: 10.0, cell_up_m: 5.0}
obstacles:
  cells: [[3, 3, 0], [3, 3, 1]]
  boxes:
    - {min: [5, 0, 0], max: [5, 2, 3]}
  density: 0.1
  seed: 3
stations: [[2, 6, 0]]
safe_zones: {cells: [[6, 6, 0]], count: 1, seed: 4}
storms:
  - {cells: [[4, 4, 1]], from_step: 2, to_step: 6}
turbulence:
  - {boxes: [{min: [0, 4, 2], max: [1, 5, 3]}], alpha: 2.0}
wind:
  model: schedule
  epochs:
    - {from_step: 0, prevailing: [1, 0, 0]}
    - {from_step: 5, prevailing: [0, 0, 0], cells: [[2, 2, 2, 0, 1, 0]]}
fuel: {capacity: 20, refuel: 10}
separation: 1
fleet:
  drones:
    - {id: alpha, start: [0, 0, 0], goal: [7, 7, 0]}
    - {id: 7, start: [0, 7, 1], goal: [7, 4, 1], start_step: 2, endpoint: "udpout:127.0.0.1:14560"}
  generate: {count: 2, seed: 9, min_distance: 3, altitude: [0, 1]}
events:
  - {type: wind, step: 10, announced: false, prevailing: [0, -1, 0]}
  - {type: storm, step: 3, notice_steps: 2, boxes: [{min: [1, 1, 1], max: [2, 2, 1]}], to_step: 8}
  - {type: obstacle, step: 4, cells: [[6, 3, 2]]}
  - {type: traffic, step: 1, ident: N123AB, icao: 0xABC123, start: [0, 3, 3], velocity: [1, 0, 0], duration_steps: 8}
  - {type: goal, step: 6, drone: alpha, goal: [7, 6, 1]}
run: {step_s: 0.5, rate: 4.0, horizon: 60, objective: steps, lead_steps: 3, seed: 11}
