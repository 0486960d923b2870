# How robust the grasp is: Monte Carlo over the realistic scenario's uncertainty, every mapper, 200 draws each.
# Drawn here: the object's mass ×0.5–1.5 and the fingertip friction ×0.7–1.3 (uniform). Each draw also has
# its own scenario seed (from the study's seed and the draw's index), from which the realistic scenario's
# link-length errors, encoder offsets and sensor noise are drawn; the three mappers see the same draws.
scenario: realistic
random:
  uncertainty.object_mass_scale: {uniform: [0.5, 1.5]}
  uncertainty.friction_scale: {uniform: [0.7, 1.3]}
samples: 200
controllers: [analytic, dls, neural]
duration: 5.0      # [s]: one period of the paper's trajectory
seed: 0
metric: rms_position_error_m
