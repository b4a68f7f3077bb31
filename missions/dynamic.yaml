# A dynamic scenario (issue 5 item 6): every kind of change the ground station must handle in one flight.
# Fly it with faults as the end-to-end test does:
#   groundctl fly missions/dynamic.yaml --headless --loss 0.2 --kill e@6
# What happens (mission steps):
#   - announced wind (known at 1, from 3): a tailwind east along a's corridor (y=2) -> "wind" replans;
#   - announced storm (known at 1, 5 <= s < 14) across b's corridor (x 7-8, y 4-7) -> "closure" replans;
#   - announced goal reassignment of c (known at 3, at 5) -> "goal" replan;
#   - unannounced obstacle at (4, 11, 2) on d's first route from step 2: d holds, reports it -> "closure";
#   - unannounced crosswind north over x 9-11, y 9-10 from step 8: drones crossing it burn more than planned or
#     are pushed off their route -> "deviation" replans, and the WIND reports are learnt;
#   - ADS-B traffic (not announced) flying south along x=11 from step 4 -> "traffic" replans;
#   - e stops answering at step 6 (--kill e@6): it flies its uploaded mission; its plan stands for it.
name: dynamic
description: wind, storm, obstacle, traffic, goal change, packet loss and a silent vehicle in one flight
grid:
  size: [16, 20, 6]
  frame: {origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: 408.0, cell_m: 10.0, cell_up_m: 5.0}
stations: [[6, 12, 2]]
safe_zones: [[3, 8, 2], [12, 4, 2]]
wind: {model: calm}
fuel: {capacity: 40, refuel: 10}   # headroom: holding at an obstacle or fighting a crosswind burns fuel (at 30,
# c ran dry in 1 of about 10 runs after repeated deviation replans in the unannounced crosswind; see docs/flight.md)
separation: 0
fleet:
  drones:
    - {id: a, start: [1, 2, 2], goal: [13, 2, 2]}
    - {id: b, start: [1, 6, 2], goal: [13, 6, 2]}
    - {id: c, start: [1, 10, 2], goal: [13, 10, 2]}
    - {id: d, start: [1, 14, 2], goal: [13, 14, 2]}
    - {id: e, start: [13, 17, 2], goal: [1, 17, 2]}
events:
  - {type: wind, step: 3, notice_steps: 2, cells: [[2, 2, 2, 1, 0, 0], [3, 2, 2, 1, 0, 0], [4, 2, 2, 1, 0, 0], [5, 2, 2, 1, 0, 0], [6, 2, 2, 1, 0, 0], [7, 2, 2, 1, 0, 0], [8, 2, 2, 1, 0, 0], [9, 2, 2, 1, 0, 0], [10, 2, 2, 1, 0, 0], [11, 2, 2, 1, 0, 0], [12, 2, 2, 1, 0, 0]]}
  - {type: storm, step: 5, notice_steps: 4, to_step: 14, boxes: [{min: [7, 4, 0], max: [8, 7, 5]}]}
  - {type: goal, step: 5, notice_steps: 2, drone: c, goal: [13, 12, 2]}
  - {type: obstacle, step: 2, announced: false, cells: [[4, 11, 2]]}
  - {type: wind, step: 8, announced: false, cells: [[9, 9, 2, 0, 1, 0], [10, 9, 2, 0, 1, 0], [11, 9, 2, 0, 1, 0], [9, 10, 2, 0, 1, 0], [10, 10, 2, 0, 1, 0], [11, 10, 2, 0, 1, 0]]}
  - {type: traffic, step: 4, announced: false, ident: TFC01, icao: 0x4B1801, start: [11, 19, 2],
     velocity: [0, -1, 0], duration_steps: 22}
run: {step_s: 1.0, rate: 1.0, horizon: 40, objective: fuel, lead_steps: 6, seed: 7}
