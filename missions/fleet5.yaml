# The paper's setup (section 5.1): 30x30x30 grid, 15% random obstacles, 3 refuelling stations,
# wind changing every 5 steps, fuel capacity 20, refuel 10, 5 drones with unique random goals.
name: fleet5
description: The paper's five-drone setup
grid:
  size: [30, 30, 30]
  frame: {origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: 408.0, cell_m: 10.0, cell_up_m: 5.0}
obstacles: {density: 0.15, seed: 5}
stations: {count: 3, seed: 5}
wind: {model: seeded, seed: 5, period: 5, epochs: 8, bands: 3, variation: 0.1}
fuel: {capacity: 20, refuel: 10}
separation: 0
fleet:
  generate: {count: 5, seed: 5, min_distance: 18}
run: {step_s: 1.0, rate: 1.0, horizon: 120, objective: fuel, lead_steps: 2, seed: 5}
