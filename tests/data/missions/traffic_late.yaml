# A late ADS-B sighting (tests/groundctl/test_controller_guard.py): unannounced traffic first seen three steps
# before it crosses drone a's corridor, at 10 steps/s. The part of a's route it is committed to (the lead)
# ends next to the aircraft's track, where every move lands in its buffer: the replan finds no route. Rather
# than land, a is held (LOITER) where it is, replanned from the hold, and resumed.
name: traffic_late
description: traffic seen too late for the route a is committed to
grid:
  size: [14, 10, 3]
  frame: {origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: 408.0, cell_m: 10.0, cell_up_m: 5.0}
stations: [[3, 9, 1]]
safe_zones: [[10, 9, 1]]
wind: {model: calm}
fuel: {capacity: 60, refuel: 10}
separation: 0
fleet:
  drones:
    - {id: a, start: [1, 2, 1], goal: [12, 2, 1]}
events:
  - {type: traffic, step: 5, announced: false, ident: LATE1, icao: 0x4B1811, start: [8, 4, 1],
     velocity: [0, -1, 0], duration_steps: 8}
run: {step_s: 1.0, rate: 10.0, horizon: 60, objective: fuel, lead_steps: 2, seed: 1}
