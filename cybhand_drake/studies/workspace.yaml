# How far and how fast the grasp carries the object: y amplitude × period on the ideal scenario, until the reach or the grasp gives out.
# The paper's trajectory is 10 mm along y (and 5 mm along z) with a 5 s period; here the object moves along y alone.
# Reach: finger 1's abduction runs out between 20 and 25 mm (those runs fail their reach check before simulating).
scenario: ideal
set:
  trajectory.amplitude: [0, 0, 0, 0, 0, 0]
grid:
  trajectory.amplitude[1]: [0.005, 0.01, 0.015, 0.02, 0.025]   # [m]
  trajectory.period: [0.1, 0.15, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0]   # [s]
controllers: [analytic]
duration: 5.0      # [s]: at least one period of every cell; a run that drops the object stops there
seed: 0
metric: rms_position_error_m
