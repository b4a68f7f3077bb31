name: nogrid
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
