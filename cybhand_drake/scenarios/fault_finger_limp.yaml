# Fault: finger 2's motors give no torque from 0.5 s on; the controller holds the object with the other three.
simulation:
  duration: 2.0
faults:
  - kind: finger_limp
    start: 0.5
    finger: 2
