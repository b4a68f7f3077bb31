# Issue 12: b's start pad is held by a at step 2 (a waits there for the wall of storm to lift), and
# the pad itself is closed for steps 5-6: b must not take off into that storm.
grid: {size: [6, 2, 1]}
safe_zones: [[0, 0, 0]]
storms: [{cells: [[1, 0, 0], [1, 1, 0]], from_step: 0, to_step: 5}, {cells: [[0, 0, 0]], from_step: 5, to_step: 7}]
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [5, 0, 0]}
    - {id: b, start: [0, 0, 0], goal: [4, 1, 0], start_step: 2}
