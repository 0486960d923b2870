"""cybhand-drake: a Drake model of a neural multi-finger hand controller.

The four-fingered CYBHAND-style hand grasps a free object under point contact with
Coulomb friction; a Cartesian PID computed-torque law (Eq. 11 of the CYBHAND paper)
moves the object along a reference trajectory, with the hand's inverse Jacobian
computed analytically, by damped least squares, or by a trained network.
"""

__version__ = "0.1.0"
