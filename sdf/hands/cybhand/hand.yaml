# The CYBHAND-style hand: four fingers of three joints at 90° around a palm (the default hand)
name: cybhand
model: cybhand.sdf
packages: {cybhand: .}
palm:
  link: palm
  pose: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
fingers:
  - {name: finger_1, tip: finger_1::distal}
  - {name: finger_2, tip: finger_2::distal}
  - {name: finger_3, tip: finger_3::distal}
  - {name: finger_4, tip: finger_4::distal}
grasp:
  object_position: [0.0, 0.0, 0.085]
  contact_elevation: -0.35
  joint_guess: [0.0, -0.4, 1.6]
