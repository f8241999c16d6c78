# aff-sitl campaign docs/examples/modes_seeds.yaml: the paper scenario, three guidance laws,
# a noisy LOS sensor and five noise seeds on the point mass (15 runs, 200 s each).
name: modes_seeds
duration: 200
factors:
  seed: 5
  guidance: [adaptive, proportional, acceleration]
  los_preset: [noisy]
