grid: {size: [10, 10, 5]}
obstacles:
  boxes:
    - {min: [4, 4, 0], max: [2, 6, 1]}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
