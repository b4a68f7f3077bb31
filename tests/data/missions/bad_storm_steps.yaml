grid: {size: [10, 10, 5]}
storms:
  - {cells: [[4, 4, 0]], from_step: 8, to_step: 8}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
