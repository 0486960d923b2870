# A three-finger hand of our own design, three joints per finger, at the scale of the Shadow DEX-EE (sdf/README.md)
name: three_finger
model: three_finger.sdf
packages: {three_finger: .}
palm:
  link: palm
  pose: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
fingers:
  - {name: finger_1, tip: finger_1::distal}
  - {name: finger_2, tip: finger_2::distal}
  - {name: finger_3, tip: finger_3::distal}
