grid: {size: [3, 3, 1]}
fleet:
  generate: {count: 20, seed: 1}
