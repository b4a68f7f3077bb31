grid: {size: [10, 10, 5]}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [9, 9, 0]}
events:
  - type: traffic
    step: 2
    ident: N1
    icao: 0x123
    start: [0, 5, 4]
    velocity: [1, 0]
    duration_steps: 5
