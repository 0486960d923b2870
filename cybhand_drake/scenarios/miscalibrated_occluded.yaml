# The miscalibrated hand with the camera lost from 1 s on, for 10 s: the pose is what the hand's kinematics say.
#
# The same hand as `miscalibrated` (the same seed and uncertainty draw it), so a
# calibration collected on that scenario applies here.
base: miscalibrated
simulation:
  duration: 10.0
faults:
  - kind: camera_dropout
    start: 1.0
