grid: {size: [10, 10, 5]}
wind:
  model: schedule
  epochs:
    - {from_step: 0, prevailing: [2, 0, 0]}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
