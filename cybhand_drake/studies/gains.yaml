# Which gains: Kp × Kd under the realistic scenario's sensing and actuation, to set beside cybhand linearize's stability map.
# Compare with: cybhand linearize --scenario realistic --sweep-kp 1000,3000,10000,30000,100000 --sweep-kd 30,100,200,500,1000
scenario: realistic
grid:
  gains.kp: [1.0e3, 3.0e3, 1.0e4, 3.0e4, 1.0e5]   # [1/s^2], every axis
  gains.kd: [30.0, 100.0, 200.0, 500.0, 1000.0]   # [1/s], every axis
controllers: [analytic]
duration: 3.0      # [s]
seed: 0
metric: rms_position_error_m
