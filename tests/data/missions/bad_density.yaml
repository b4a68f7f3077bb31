grid: {size: [10, 10, 5]}
obstacles: {density: 1.5, seed: 2}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
