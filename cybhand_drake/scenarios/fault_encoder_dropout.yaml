# Fault: the joint encoders' readings freeze for 50 ms (from 0.5 s on) while the object follows the paper's trajectory.
#
# Encoders with the Allegro hand's 8.9e-5 rad step and 20 Hz filtered rates, no noise;
# the object pose is the true one.
simulation:
  duration: 2.0
sensing:
  joint_angle_resolution: 8.9e-5
  velocity_filter_hz: 20.0
faults:
  - kind: encoder_dropout
    start: 0.5
    duration: 0.05
