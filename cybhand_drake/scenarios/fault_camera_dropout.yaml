# Fault: the camera's frames freeze for 0.5 s (from 0.5 s on) while the object follows the paper's trajectory.
#
# The camera is the realistic scenario's (100 Hz, 20 ms late) without its noise, the
# rest of the loop ideal; the pose estimate goes on from the fingertip kinematics.
simulation:
  duration: 2.0
sensing:
  object_pose_source: camera
  camera_rate_hz: 100.0
  camera_latency_s: 0.02
faults:
  - kind: camera_dropout
    start: 0.5
    duration: 0.5
