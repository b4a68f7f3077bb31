# Five ArduCopter SITL copters (started by groundctl, speedup 5) on diagonal routes that cross in a 24x24x6
# world (a diagonal has one fuel-optimal path: no zigzag a copter cannot fly at 2 s a step); the benchmark benchmarks.ardupilot flies it. Run inside ../shared/ardupilot/loopback.
name: sitl5
grid:
  size: [24, 24, 6]
  frame: {origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: 408.0, cell_m: 10.0, cell_up_m: 5.0}
obstacles: {boxes: [{min: [15, 3, 0], max: [16, 4, 3]}]}
fuel: {capacity: 40, refuel: 10}
separation: 1
battery: {mah_per_unit: 18, tolerance: 2.0}
fleet:
  drones:
    - {id: d1, start: [2, 2, 1], goal: [20, 20, 1]}
    - {id: d2, start: [20, 2, 1], goal: [2, 20, 1], start_step: 6}
    - {id: d3, start: [2, 14, 3], goal: [12, 4, 3]}
    - {id: d4, start: [8, 2, 3], goal: [20, 14, 3]}
    - {id: d5, start: [22, 10, 1], goal: [14, 18, 1]}
ardupilot: {speedup: 5}
run: {step_s: 2.0, horizon: 80, objective: fuel, lead_steps: 2}
