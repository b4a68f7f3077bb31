grid: {size: [30, 30, 30]}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
    - {id: b, start: [1, 0, 0], goal: [9, 8, 0]}
    - {id: c, start: [2, 0, 0],
       goal: [31, 4, 2]}
