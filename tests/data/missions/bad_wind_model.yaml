grid: {size: [10, 10, 5]}
wind: {model: hurricane}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
