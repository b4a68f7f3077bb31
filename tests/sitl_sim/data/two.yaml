# Two drones on a small calm grid: the emulator's CLI and MAVProxy interop tests.
name: two
grid:
  size: [8, 8, 4]
  frame: {origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: 400.0, cell_m: 10.0, cell_up_m: 5.0}
fuel: {capacity: 20, refuel: 10}
fleet:
  drones:
    - {id: a, start: [1, 1, 1], goal: [4, 1, 1]}
    - {id: b, start: [1, 5, 1], goal: [4, 5, 1]}
run: {step_s: 1.0, rate: 20.0, horizon: 40}
