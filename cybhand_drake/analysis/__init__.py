"""Analysis of the closed loop: exact linearisation, stability, grasp quality, their figures and report; the calibration study."""
