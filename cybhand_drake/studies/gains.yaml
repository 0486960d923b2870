# Which gains: Kp × Kd under the realistic scenario's sensing and actuation, to set beside cybhand linearize's stability map.
# Compare with: cybhand linearize --scenario realistic --sweep-kp 500,1000,1500,2000,3000 --sweep-kd 60,100,150,200,300
# (the same grid, Ki at the scenario's 2000 1/s^3 in both).
scenario: realistic
grid:
  gains.kp: [500.0, 1000.0, 1500.0, 2000.0, 3000.0]   # [1/s^2], every axis
  gains.kd: [60.0, 100.0, 150.0, 200.0, 300.0]        # [1/s], every axis
controllers: [analytic]
duration: 5.0      # [s]
seed: 0
metric: rms_position_error_m
