"""Compiled float kernels of the per-step computations of the closed loop, a module by concept.

The systems of :mod:`cybhand_drake.systems` exist in float and AutoDiffXd. In
AutoDiffXd (linearisation) they evaluate through Drake's kinematics and the numpy
grasp mathematics of :mod:`cybhand_drake.grasp_math`. In float, at every 1 ms step of
a simulation, the same quantities come from the numba kernels here, which cost a few
microseconds where a chain of Python and pybind calls costs hundreds:

The modules: :mod:`~cybhand_drake.kernels.parameters` (what is read from the plant),
:mod:`~cybhand_drake.kernels.linalg` (small linear algebra and rotations),
:mod:`~cybhand_drake.kernels.kinematics`, :mod:`~cybhand_drake.kernels.dynamics`,
:mod:`~cybhand_drake.kernels.control` (Eq. 11), :mod:`~cybhand_drake.kernels.estimation`
(the pose estimator) and :mod:`~cybhand_drake.kernels.features` (the network's inputs).
Each public kernel is importable from the package:

- :func:`finger_kinematics`: each finger's body poses, joint axes and joint origins;
- :func:`grasp_contacts`: contact points, normals, lever arms and the Jacobians κ_i;
- :func:`contact_bias`: κ̇_i Θ̇_i, the bias acceleration of each contact point;
- :func:`joint_motion`: N = κ_h⁻¹ Gᵀ and b, exact or damped least squares, and
  :func:`mapper_motion` the analytic mapper's whole evaluation from the state;
- :func:`hand_inverse_dynamics`: M_h Θ̈ + N_h and the gravity torques C_h;
- :func:`object_twist_from_joints`: the object's twist from the fingertips' motion, and
  :func:`estimator_motion`, :func:`estimator_update` the pose estimator's output and update;
- :func:`rpy_to_angular`: the desired twist and acceleration from roll-pitch-yaw rates;
- :func:`network_features`: the state features a neural mapper's network reads;
- :func:`eq11`: every term of the controller's Eq. 11, and its integral states' next
  value as an affine map of the joint torques the contacts cause (from which the
  fingertip forces are estimated, :func:`contact_forces`).

They follow numpy's error model: a division by zero (a fingertip centre inside a box,
a singular finger Jacobian) gives inf or NaN, which the simulation reports as a failed
or dropped run, as the numpy path did, rather than raising from inside a callback.

Nothing geometric or inertial is written here: :class:`HandParameters` reads the joint
frames, axes and spatial inertias from the MultibodyPlant built from the SDF. Tests
check each kernel against Drake (Jacobians, bias accelerations,
``CalcInverseDynamics``, gravity forces) and Eq. 11 against the Drake path that the
AutoDiffXd systems use, evaluated in float. The parameters are copied when read: a
later change to a HandModel's attributes reaches the Drake path only.

Frames as in :mod:`cybhand_drake.hand`: W world, O object, B_ij the j-th link of
finger i, palm to tip (for the default hand: knuckle, proximal, distal), F_ij / M_ij the
joint frames on parent and child.
"""

from cybhand_drake.kernels.control import TermLayout, contact_forces, eq11, rpy_to_angular, term_layout, terms
from cybhand_drake.kernels.dynamics import hand_inverse_dynamics
from cybhand_drake.kernels.estimation import estimator_motion, estimator_update, object_twist_from_joints
from cybhand_drake.kernels.features import network_features
from cybhand_drake.kernels.kinematics import contact_bias, finger_kinematics, grasp_contacts, joint_motion, mapper_motion
from cybhand_drake.kernels.linalg import quaternion_rotation
from cybhand_drake.kernels.parameters import HandParameters

__all__ = [
    "HandParameters",
    "TermLayout",
    "term_layout",
    "terms",
    "contact_bias",
    "contact_forces",
    "eq11",
    "estimator_motion",
    "estimator_update",
    "finger_kinematics",
    "grasp_contacts",
    "hand_inverse_dynamics",
    "joint_motion",
    "mapper_motion",
    "network_features",
    "object_twist_from_joints",
    "quaternion_rotation",
    "rpy_to_angular",
]

# State layout the kernels read (checked by :class:`cybhand_drake.hand.HandModel`), for a
# hand of F fingers of J joint slots: q = (Θ_h (FJ), quaternion w x y z, p_WO), v = (Θ̇_h (FJ), ω_WO, v_WO).
# Every kernel takes F and J from the shapes of its parameters (numba compiles one version for all hands).
# A hand of uneven fingers is padded to J slots a finger (``HandModel.padded_state``): a padding
# slot is a fixed joint of zero axis and zero mass at the finger's base, which the kernels'
# arithmetic carries as a zero column of κ_i and a zero row of every joint vector.
