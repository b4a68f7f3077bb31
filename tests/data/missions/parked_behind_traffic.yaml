# An aircraft hovers across the strip for longer than the horizon: drone a cannot reach its goal, flies to
# the pad next to its start and stays parked there (tests/planner/test_plan_doc.py: "parked" in the plan
# document).
grid: {size: [6, 1, 1]}
safe_zones: [[1, 0, 0]]
fleet:
  drones:
    - {id: a, start: [0, 0, 0], goal: [5, 0, 0]}
events:
  - {type: traffic, step: 0, announced: true, ident: HOVER1, icao: 0x4B1812, start: [4, 0, 0], velocity: [0, 0, 0],
     duration_steps: 60}
run: {horizon: 10}
