# Fault: a 0.5 N knock along +y on the object for 0.1 s at 0.5 s, on the paper's trajectory.
simulation:
  duration: 2.0
faults:
  - kind: push
    start: 0.5
    duration: 0.1
    force: [0.0, 0.5, 0.0]
