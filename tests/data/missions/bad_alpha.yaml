grid: {size: [10, 10, 5]}
turbulence:
  - {cells: [[4, 4, 0]], alpha: 1.0}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
