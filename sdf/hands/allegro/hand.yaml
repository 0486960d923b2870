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
grasp:
  object_position: [-0.04, 0, 0.075]
  contact_elevation: -0.35
  joint_guess:
    - [0, 0.9, 1.2, 1.0]
    - [0, 0.9, 1.2, 1.0]
    - [0, 0.9, 1.2, 1.0]
    - [0.9, 0.9, 0.8, 1.3]
  contact_azimuth: [1.7453292519943295, 3.141592653589793, -1.7453292519943295, 0.7853981633974483]
