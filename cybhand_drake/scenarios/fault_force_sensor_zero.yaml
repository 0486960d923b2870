# Fault: finger 2's force sensor reads zero from 0.5 s on, on the paper's trajectory.
simulation:
  duration: 2.0
faults:
  - kind: force_sensor_zero
    start: 0.5
    finger: 2
