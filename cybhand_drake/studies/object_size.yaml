# How small and how large a sphere each shipped hand holds: its diameter from 10 to 110 mm on the ideal scenario, every mapper.
# The default hand's grasp keeps its place (the object position and contact elevation of its description); the others,
# whose descriptions give no grasp values, are planned for each sphere. Each sphere's mass follows the shipped 60 mm
# sphere's density. The reach check's singularity threshold is lowered to 0.1 mm/rad, so that a
# run near a singular finger is simulated rather than refused; the summary gives, beside the RMS error, the smallest finger
# singular value along each run, where the exact inverse (analytic), damped least squares (dls) and the network (neural,
# each hand's own) may part ways.
scenario: ideal
set:
  grasp.singular_sigma: 1.0e-4   # [m/rad]
grid:
  grasp.hand: [cybhand, three_finger, allegro]
  grasp.object: ["sphere:0.010", "sphere:0.014", "sphere:0.016", "sphere:0.017", "sphere:0.020", "sphere:0.030",
                 "sphere:0.045", "sphere:0.060", "sphere:0.070", "sphere:0.080", "sphere:0.100", "sphere:0.107",
                 "sphere:0.108", "sphere:0.110"]   # [m]
controllers: [analytic, dls, neural]
duration: 5.0      # [s]: one period of the paper's trajectory, whose second half is where the smallest and largest give out
seed: 0
metric: [rms_position_error_m, min_finger_sigma_m_per_rad]
