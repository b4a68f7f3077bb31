# Two drones on a small calm grid with one station: plans in milliseconds.
name: tiny
grid: {size: [8, 8, 3]}
obstacles:
  boxes: [{min: [3, 0, 0], max: [3, 6, 2]}]
stations: [[5, 7, 0]]
safe_zones: [[0, 7, 0]]
storms:
  - {cells: [[2, 7, 0]], from_step: 0, to_step: 3}
turbulence:
  - {cells: [[4, 7, 0]], alpha: 2.0}
wind:
  model: schedule
  epochs:
    - {from_step: 0, cells: [[6, 6, 0, 0, 1, 0]]}
    - {from_step: 4, prevailing: [1, 0, 0]}
fuel: {capacity: 12, refuel: 6}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [7, 0, 0]}
    - {id: b, start: [1, 1, 1], goal: [6, 2, 1], start_step: 1}
run: {horizon: 40}
