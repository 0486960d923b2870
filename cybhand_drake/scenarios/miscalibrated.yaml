# The realistic hand with its kinematics far from the SDF's: link lengths 3 %, encoder offsets 0.02 rad.
#
# Everything else is the realistic scenario's (base: realistic). The errors are a
# hand whose links are made to a loose tolerance and whose encoders were zeroed by
# eye; calibrated by `cybhand collect` and `cybhand calibrate` on this very scenario
# (its seed draws the hand), the controller's model takes the identified values
# with `calibration: FILE` or `cybhand simulate --calibration FILE`.
base: realistic
uncertainty:
  link_length_error: 0.03
  joint_offset_error: 0.02
