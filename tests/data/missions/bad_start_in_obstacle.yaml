grid: {size: [10, 10, 5]}
obstacles:
  boxes: [{min: [0, 0, 0], max: [1, 1, 1]}]
fleet:
  drones:
    - {id: a, start: [1, 1, 0], goal: [9, 9, 0]}
