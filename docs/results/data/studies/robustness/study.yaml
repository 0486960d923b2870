name: robustness
runs: 90
plan: 0ccbd76119ece13b
spec:
  scenario: realistic
  random:
    uncertainty.object_mass_scale:
      uniform:
      - 0.5
      - 1.5
    uncertainty.friction_scale:
      uniform:
      - 0.7
      - 1.3
  samples: 30
  controllers:
  - analytic
  - dls
  - neural
  duration: 5.0
  seed: 0
  metric: rms_position_error_m
