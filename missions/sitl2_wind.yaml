# sitl2.yaml in a steady wind of 5 m/s blowing north (one cell per step), for SITL (SIM_WIND_SPD 5, SIM_WIND_DIR 180) and the emulator alike.
# Run inside a loopback-only network namespace: ../shared/ardupilot/loopback groundctl fly missions/sitl2_wind.yaml --headless
name: sitl2_wind
grid:
  size: [20, 16, 6]
  frame: {origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: 408.0, cell_m: 10.0, cell_up_m: 5.0}
obstacles: {boxes: [{min: [5, 11, 0], max: [6, 12, 2]}]}
wind: {model: schedule, epochs: [{from_step: 0, prevailing: [0, 1, 0]}]}
fuel: {capacity: 30, refuel: 10}
separation: 1
battery: {mah_per_unit: 18, tolerance: 2.0}
fleet:
  drones:
    - {id: d1, start: [2, 2, 1], goal: [15, 12, 1]}
    - {id: d2, start: [15, 2, 1], goal: [2, 12, 1], start_step: 3}
ardupilot: {speedup: 5}
run: {step_s: 2.0, horizon: 60, objective: fuel, lead_steps: 2}
