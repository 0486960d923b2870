# The Allegro right hand (Wonik Robotics) as Drake's models ship it, unchanged (sdf/README.md)
name: allegro
model: allegro_hand_description/sdf/allegro_hand_description_right.sdf
packages: {drake_models: .}
palm:
  link: hand_root
  pose: {xyz: [0.0475, 0, -0.0111], rpy: [0, -1.5707963267948966, 0]}
fingers:
  - {name: index, tip: link_3}
  - {name: middle, tip: link_7}
  - {name: ring, tip: link_11}
  - {name: thumb, tip: link_15}
contact_properties: {stiffness: 1.0e5, dissipation: 20.0, relaxation_time: 0.002, friction: 1.0}
