# The Allegro right hand (Wonik Robotics): Drake's published model without meshes, palm up (sdf/README.md)
name: allegro
model: allegro.sdf
packages: {}
palm:
  link: hand_root
  pose: {xyz: [0.0475, 0, -0.0111], rpy: [0, -1.5707963267948966, 0]}
fingers:
  - {name: index, tip: link_3}
  - {name: middle, tip: link_7}
  - {name: ring, tip: link_11}
  - {name: thumb, tip: link_15}
