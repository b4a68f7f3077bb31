# Drone "b" has its goal walled in: `groundctl plan` reports it infeasible and exits 1.
name: walled
grid: {size: [6, 6, 2]}
obstacles:
  boxes:
    - {min: [3, 3, 0], max: [5, 3, 1]}
    - {min: [3, 4, 0], max: [3, 5, 1]}
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [2, 2, 0]}
    - {id: b, start: [0, 1, 0], goal: [5, 5, 0]}
