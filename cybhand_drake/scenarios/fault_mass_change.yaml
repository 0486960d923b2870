# Fault: the object's mass doubles at 0.5 s (something poured in), on the paper's trajectory; the controller keeps the nominal mass.
simulation:
  duration: 2.0
faults:
  - kind: mass_change
    start: 0.5
    scale: 2.0
