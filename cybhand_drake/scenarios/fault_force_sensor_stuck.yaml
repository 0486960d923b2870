# Fault: finger 2's force sensor sticks at its reading of 0.5 s, for good, on the paper's trajectory.
simulation:
  duration: 2.0
faults:
  - kind: force_sensor_stuck
    start: 0.5
    finger: 2
