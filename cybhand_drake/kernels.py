"""Compiled float kernels of the per-step computations of the closed loop.

The systems of :mod:`cybhand_drake.systems` exist in float and AutoDiffXd. In
AutoDiffXd (linearisation) they evaluate through Drake's kinematics and the numpy
grasp mathematics of :mod:`cybhand_drake.grasp_math`. In float, at every 1 ms step of
a simulation, the same quantities come from the numba kernels here, which cost a few
microseconds where a chain of Python and pybind calls costs hundreds:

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

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit

from cybhand_drake.errors import ModelError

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

#: State layout the kernels read (checked by :class:`cybhand_drake.hand.HandModel`), for a
#: hand of F fingers of J joint slots: q = (Θ_h (FJ), quaternion w x y z, p_WO), v = (Θ̇_h (FJ), ω_WO, v_WO).
#: Every kernel takes F and J from the shapes of its parameters (numba compiles one version for all hands).
#: A hand of uneven fingers is padded to J slots a finger (``HandModel.padded_state``): a padding
#: slot is a fixed joint of zero axis and zero mass at the finger's base, which the kernels'
#: arithmetic carries as a zero column of κ_i and a zero row of every joint vector.


@dataclass(frozen=True)
class HandParameters:
    """Kinematic, inertial and contact parameters of hand and object, from a float plant.

    F is the number of fingers, each of J revolute joint slots (a shorter finger's
    padding first: zero axis, zero mass, at its base).

    Attributes:
        X_PF: (F, J, 4, 4) pose of each joint's parent frame F: in W for the first joint
            (the palm is welded to the world), in the previous link's frame after it [m].
        axis: (F, J, 3) joint axes, in F (= in M) [-].
        X_MB: (F, J, 4, 4) pose of each link's body frame in its joint's child frame M [m].
        p_TipS: (F, 3) each finger's fingertip sphere centre in its distal-link frame [m].
        box: whether the object is a box (else a sphere).
        half_size: (3,) the object's half extents [m].
        mass: (F, J) link masses [kg].
        com: (F, J, 3) centres of mass in B [m].
        inertia: (F, J, 3, 3) rotational inertias about the centre of mass, in B [kg m²].
        reflected_inertia: (F, J) actuator rotor inertias reflected to the joints [kg m²].
        gravity: (3,) gravity acceleration in W [m/s²].
        object_inertia: (10,) object mass [kg], then its rotational inertia about O in O,
            row-major [kg m²].
    """

    X_PF: np.ndarray
    axis: np.ndarray
    X_MB: np.ndarray
    p_TipS: np.ndarray
    box: bool
    half_size: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    reflected_inertia: np.ndarray
    gravity: np.ndarray
    object_inertia: np.ndarray

    @classmethod
    def from_hand(cls, hand) -> "HandParameters":
        """Read the parameters of a float :class:`~cybhand_drake.hand.HandModel`'s plant.

        Raises:
            ModelError: the plant is not the hand's n joints and one free object, or a finger
                is not a serial chain from a link welded to the world to its distal link.
        """
        F, J, n = hand.F, hand.J, hand.n
        if (hand.nq, hand.nv) != (n + 7, n + 6):
            raise ModelError(f"the kernels need {n} hand joints and one free object, got nq = {hand.nq}, nv = {hand.nv}")
        plant = hand.plant
        context = plant.CreateDefaultContext()
        welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
        reflected = {}
        for index in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(index)
            reflected[int(actuator.joint().index())] = actuator.default_reflected_inertia()
        X_PF, axis, X_MB, mass, com, inertia, rotor = [], [], [], [], [], [], []
        for finger, cols in enumerate(hand.finger_joints):
            joints = hand.joints[cols]
            parent = joints[0].parent_body()
            if int(parent.index()) not in welded:
                raise ModelError(f"finger {finger + 1}'s first joint must hang from a link welded to the world")
            X_WP = plant.EvalBodyPoseInWorld(context, parent)
            for k in range(J - len(joints)):  # the padding slots: fixed at the finger's base
                X_PF.append(X_WP.GetAsMatrix4() if k == 0 else np.eye(4))
                axis.append(np.zeros(3))
                X_MB.append(np.eye(4))
                mass.append(0.0)
                com.append(np.zeros(3))
                inertia.append(np.zeros((3, 3)))
                rotor.append(0.0)
            padded = len(joints) < J
            for j, joint in enumerate(joints):
                if j > 0 and joint.parent_body().index() != joints[j - 1].child_body().index():
                    raise ModelError(f"finger {finger + 1}'s joints must form a serial chain")
                X_P = joint.frame_on_parent().GetFixedPoseInBodyFrame()
                X_PF.append((X_WP @ X_P if j == 0 and not padded else X_P).GetAsMatrix4())
                axis.append(joint.revolute_axis())
                X_MB.append(joint.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4())
                spatial = _welded_inertia(plant, context, joint.child_body())
                mass.append(spatial.get_mass())
                com.append(spatial.get_com())
                inertia.append(spatial.Shift(spatial.get_com()).CalcRotationalInertia().CopyToFullMatrix3())
                rotor.append(reflected.get(int(joint.index()), 0.0))
            if joints[-1].child_body().index() != hand.tip_bodies[finger].index():
                raise ModelError(f"finger {finger + 1}'s last joint must carry its distal link")

        def stack(values, shape):
            return np.ascontiguousarray(np.reshape(values, shape), dtype=float)

        geometry = hand.geometry
        return cls(
            X_PF=stack(X_PF, (F, J, 4, 4)),
            axis=stack(axis, (F, J, 3)),
            X_MB=stack(X_MB, (F, J, 4, 4)),
            p_TipS=stack(geometry.p_TipS, (F, 3)),
            box=geometry.object_shape == "box",
            half_size=stack(geometry.object_half_size, (3,)),
            mass=stack(mass, (F, J)),
            com=stack(com, (F, J, 3)),
            inertia=stack(inertia, (F, J, 3, 3)),
            reflected_inertia=stack(rotor, (F, J)),
            gravity=stack(hand.gravity, (3,)),
            object_inertia=stack(np.r_[hand.object_mass, np.ravel(hand.I_O)], (10,)),
        )

    @property
    def geometric(self) -> tuple:
        """The arguments of :func:`mapper_motion` and :func:`eq11` after the state: X_PF … half_size."""
        return self.X_PF, self.axis, self.X_MB, self.p_TipS, self.box, self.half_size

    @property
    def inertial(self) -> tuple:
        """The arguments of :func:`eq11` after the geometric ones: mass … object_inertia."""
        return self.mass, self.com, self.inertia, self.reflected_inertia, self.gravity, self.object_inertia


def _welded_inertia(plant, context, body):
    """The spatial inertia about ``body``'s origin, in its frame, of it and every link welded to it (a fingertip link below the last joint)."""
    spatial = body.default_spatial_inertia().Shift(np.zeros(3))  # a copy: += below must not change the plant's
    for other in plant.GetBodiesWeldedTo(body):
        if other.index() != body.index():
            X_BK = plant.CalcRelativeTransform(context, body.body_frame(), other.body_frame())
            spatial += other.default_spatial_inertia().ReExpress(X_BK.rotation()).Shift(-X_BK.translation())
    return spatial


# -- 3-vectors as tuples (no allocation), 3×3 matrices as arrays ------------------------
@njit(cache=True, error_model="numpy", inline="always")
def _t(a):
    return (a[0], a[1], a[2])


@njit(cache=True, error_model="numpy", inline="always")
def _store(out, a):
    out[0], out[1], out[2] = a[0], a[1], a[2]


@njit(cache=True, error_model="numpy", inline="always")
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, error_model="numpy", inline="always")
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, error_model="numpy", inline="always")
def _scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@njit(cache=True, error_model="numpy", inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, error_model="numpy", inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, error_model="numpy", inline="always")
def _mv(A, v):
    return (
        A[0, 0] * v[0] + A[0, 1] * v[1] + A[0, 2] * v[2],
        A[1, 0] * v[0] + A[1, 1] * v[1] + A[1, 2] * v[2],
        A[2, 0] * v[0] + A[2, 1] * v[1] + A[2, 2] * v[2],
    )


@njit(cache=True, error_model="numpy", inline="always")
def _mtv(A, v):
    """Aᵀ v (the transpose is a view)."""
    return _mv(A.T, v)


@njit(cache=True, error_model="numpy", inline="always")
def _mm(A, B, out):
    """out = A B."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, error_model="numpy", inline="always")
def _translation(X):
    return (X[0, 3], X[1, 3], X[2, 3])


@njit(cache=True, error_model="numpy")
def _solve(A, B):
    """X with A X = B, Gaussian elimination with partial pivoting (A (n, n), B (n, m)); A, B kept."""
    n, m = B.shape
    a = A.copy()
    x = B.copy()
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            for j in range(m):
                x[k, j], x[p, j] = x[p, j], x[k, j]
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            for j in range(k, n):
                a[i, j] -= f * a[k, j]
            for j in range(m):
                x[i, j] -= f * x[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            s = x[k, j]
            for i in range(k + 1, n):
                s -= a[k, i] * x[i, j]
            x[k, j] = s / a[k, k]
    return x


@njit(cache=True, error_model="numpy")
def _smallest_singular_value(K):
    """σ_min of a 3×3 matrix: √ of the smallest eigenvalue of K Kᵀ, in closed form."""
    S = K @ K.T
    p1 = S[0, 1] ** 2 + S[0, 2] ** 2 + S[1, 2] ** 2
    q = (S[0, 0] + S[1, 1] + S[2, 2]) / 3.0
    p2 = (S[0, 0] - q) ** 2 + (S[1, 1] - q) ** 2 + (S[2, 2] - q) ** 2 + 2.0 * p1
    if p2 <= 0.0:
        return np.sqrt(max(q, 0.0))
    p = np.sqrt(p2 / 6.0)
    B = (S - q * np.eye(3)) / p
    det = (
        B[0, 0] * (B[1, 1] * B[2, 2] - B[1, 2] * B[2, 1])
        - B[0, 1] * (B[1, 0] * B[2, 2] - B[1, 2] * B[2, 0])
        + B[0, 2] * (B[1, 0] * B[2, 1] - B[1, 1] * B[2, 0])
    )
    phi = np.arccos(min(max(det / 2.0, -1.0), 1.0)) / 3.0
    return np.sqrt(max(q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0), 0.0))


@njit(cache=True, error_model="numpy")
def quaternion_rotation(q, out):
    """out = R_WO of a (w, x, y, z) quaternion, normalised first.

    The float twin of :func:`cybhand_drake.hand.quaternion_to_rotation`, which the Drake path uses.
    """
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    out[0, 0], out[0, 1], out[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    out[1, 0], out[1, 1], out[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    out[2, 0], out[2, 1], out[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


# -- kinematics ---------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def finger_kinematics(
    q: np.ndarray, X_PF: np.ndarray, axis: np.ndarray, X_MB: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Forward kinematics of the F fingers of J joints.

    Args:
        q: plant positions (the n = FJ hand joint angles first) [rad].
        X_PF: (F, J, 4, 4) joint parent frames (:class:`HandParameters`).
        axis: (F, J, 3) joint axes (:class:`HandParameters`).
        X_MB: (F, J, 4, 4) link body frames (:class:`HandParameters`).

    Returns:
        (R_WB (F, J, 3, 3), p_WB (F, J, 3) [m], a_W (F, J, 3) joint axes in W,
        o_W (F, J, 3) joint origins in W [m]), link by link.
    """
    F, J = X_PF.shape[0], X_PF.shape[1]
    R_WB = np.empty((F, J, 3, 3))
    p_WB = np.empty((F, J, 3))
    a_W = np.empty((F, J, 3))
    o_W = np.empty((F, J, 3))
    R_WF = np.empty((3, 3))
    R_FM = np.empty((3, 3))
    R_WM = np.empty((3, 3))
    for i in range(F):
        for j in range(J):
            X = X_PF[i, j]
            if j == 0:
                R_WF[:] = X[:3, :3]
                p_WF = _translation(X)
            else:
                _mm(R_WB[i, j - 1], X[:3, :3], R_WF)
                p_WF = _add(_t(p_WB[i, j - 1]), _mv(R_WB[i, j - 1], _translation(X)))
            k = _t(axis[i, j])
            _store(a_W[i, j], _mv(R_WF, k))
            _store(o_W[i, j], p_WF)
            # Drake's revolute joint: X_FM is a rotation by q about the axis (Rodrigues).
            c, s = np.cos(q[J * i + j]), np.sin(q[J * i + j])
            t = 1.0 - c
            x, y, z = k
            R_FM[0, 0], R_FM[0, 1], R_FM[0, 2] = c + x * x * t, x * y * t - z * s, x * z * t + y * s
            R_FM[1, 0], R_FM[1, 1], R_FM[1, 2] = y * x * t + z * s, c + y * y * t, y * z * t - x * s
            R_FM[2, 0], R_FM[2, 1], R_FM[2, 2] = z * x * t - y * s, z * y * t + x * s, c + z * z * t
            _mm(R_WF, R_FM, R_WM)
            Y = X_MB[i, j]
            _mm(R_WM, Y[:3, :3], R_WB[i, j])
            _store(p_WB[i, j], _add(p_WF, _mv(R_WM, _translation(Y))))
    return R_WB, p_WB, a_W, o_W


@njit(cache=True, error_model="numpy")
def grasp_contacts(
    q: np.ndarray, R_WB: np.ndarray, p_WB: np.ndarray, a_W: np.ndarray, o_W: np.ndarray, p_TipS: np.ndarray,
    box: bool, half_size: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Contact points of the fingertip spheres on the object, and the finger Jacobians.

    As :meth:`cybhand_drake.hand.HandModel.contacts`: C_i is the point of the object
    surface closest to the centre S_i of fingertip sphere i.

    Args:
        q: plant positions; the object's quaternion and position are read from them.
        R_WB: link rotations, from :func:`finger_kinematics` of q.
        p_WB: link positions [m], from it.
        a_W: joint axes in W, from it.
        o_W: joint origins in W [m], from it.
        p_TipS: (F, 3) each finger's sphere centre in its distal-link frame [m].
        box: False for a spherical object (radius half_size[0]), True for a box.
        half_size: (3,) the object's half extents [m].

    Returns:
        (p_WC, n_W, r (F, 3) contact points, outward normals and lever arms p_WC − p_WO,
        κ (F, 3, J) translational Jacobians of the fingertip material points at C_i [m/rad]).
    """
    F, J = a_W.shape[0], a_W.shape[1]
    n = F * J
    R_WO = np.empty((3, 3))
    quaternion_rotation(q[n : n + 4], R_WO)
    p_WO = _t(q[n + 4 : n + 7])
    p_WC = np.empty((F, 3))
    n_W = np.empty((F, 3))
    r = np.empty((F, 3))
    kappa = np.empty((F, 3, J))
    for i in range(F):
        p_WS = _add(_t(p_WB[i, J - 1]), _mv(R_WB[i, J - 1], p_TipS[i]))
        p_OS = _mtv(R_WO, _sub(p_WS, p_WO))
        if box:
            p_OC = (
                min(max(p_OS[0], -half_size[0]), half_size[0]),
                min(max(p_OS[1], -half_size[1]), half_size[1]),
                min(max(p_OS[2], -half_size[2]), half_size[2]),
            )
            d = _sub(p_OS, p_OC)
            n_O = _scale(d, 1.0 / np.sqrt(_dot(d, d)))
        else:
            n_O = _scale(p_OS, 1.0 / np.sqrt(_dot(p_OS, p_OS)))
            p_OC = _scale(n_O, half_size[0])
        ri = _mv(R_WO, p_OC)
        p_C = _add(p_WO, ri)
        _store(r[i], ri)
        _store(p_WC[i], p_C)
        _store(n_W[i], _mv(R_WO, n_O))
        for j in range(J):
            col = _cross(_t(a_W[i, j]), _sub(p_C, _t(o_W[i, j])))
            kappa[i, 0, j], kappa[i, 1, j], kappa[i, 2, j] = col
    return p_WC, n_W, r, kappa


@njit(cache=True, error_model="numpy")
def contact_bias(v: np.ndarray, a_W: np.ndarray, o_W: np.ndarray, p_WC: np.ndarray) -> np.ndarray:
    """κ̇_i Θ̇_i: acceleration of the fingertip material point at C_i at zero joint acceleration.

    For the chain of finger i with joint rates θ̇_j, axes a_j and origins o_j (in W),
    column j of κ_i is a_j × (p_C − o_j), whose rate is
    (ω_{j−1} × a_j) × (p_C − o_j) + a_j × (v_C − v_{o_j}).

    Args:
        v: plant velocities (the n hand joint rates first) [rad/s].
        a_W: (F, J, 3) joint axes in W (:func:`finger_kinematics`).
        o_W: (F, J, 3) joint origins in W [m] (:func:`finger_kinematics`).
        p_WC: (F, 3) contact points in W [m] (:func:`grasp_contacts`).

    Returns:
        (F, 3) [m/s²] in W.
    """
    F, J = a_W.shape[0], a_W.shape[1]
    out = np.empty((F, 3))
    for i in range(F):
        p_C = _t(p_WC[i])
        v_C = (0.0, 0.0, 0.0)
        for j in range(J):  # a_j θ̇_j: joint j's share of the angular velocity
            v_C = _add(v_C, _cross(_scale(_t(a_W[i, j]), v[J * i + j]), _sub(p_C, _t(o_W[i, j]))))
        acc = (0.0, 0.0, 0.0)
        omega = (0.0, 0.0, 0.0)  # ω_{j−1}: joint 0 hangs from the fixed palm, its axis and origin do not move
        for j in range(J):
            s_j = _scale(_t(a_W[i, j]), v[J * i + j])
            o_j = _t(o_W[i, j])
            v_o = (0.0, 0.0, 0.0)
            for k in range(j):
                v_o = _add(v_o, _cross(_scale(_t(a_W[i, k]), v[J * i + k]), _sub(o_j, _t(o_W[i, k]))))
            acc = _add(acc, _add(_cross(_cross(omega, s_j), _sub(p_C, o_j)), _cross(s_j, _sub(v_C, v_o))))
            omega = _add(omega, s_j)
        _store(out[i], acc)
    return out


@njit(cache=True, error_model="numpy")
def joint_motion(
    v: np.ndarray, kappa: np.ndarray, r: np.ndarray, bias: np.ndarray, threshold: float, max_damping: float,
    q: np.ndarray, rest: np.ndarray, null_gains: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """N = κ_h⁺ Gᵀ and b = κ_h⁺ (Ġᵀ u̇ − κ̇_h Θ̇_h) + the null-space term, finger by finger.

    As :func:`cybhand_drake.systems.mapper.joint_motion`: κ_i⁺ is κ_i⁻¹ for a finger of
    three joints and the minimum-norm κ_iᵀ (κ_i κ_iᵀ)⁻¹ for more; with ``max_damping`` > 0
    each finger uses κ_iᵀ (κ_i κ_iᵀ + λ_i² I)⁻¹, λ_i from
    :func:`cybhand_drake.grasp_math.dls_damping` of κ_i's smallest singular value. A
    finger of more than three joints also moves in the null space of κ_i towards its
    rest posture, b_i += (I − κ_i⁺ κ_i)(k_p (θ_rest − θ_i) − k_d θ̇_i): the fingertips
    do not feel it (exactly so where no damping acts).

    Args:
        v: plant velocities (Θ̇_h and ω_WO read from them) [rad/s].
        kappa: (F, 3, J) finger Jacobians κ_i [m/rad], from :func:`grasp_contacts`.
        r: (F, 3) contact lever arms [m], from :func:`grasp_contacts`.
        bias: (F, 3) κ̇_i Θ̇_i [m/s²], from :func:`contact_bias`.
        threshold: ε [m/rad].
        max_damping: λ_max [m/rad], 0 for the exact inverse.
        q: plant positions (Θ_h read from them) [rad].
        rest: (n,) the rest posture θ_rest [rad] (read for J > 3 only).
        null_gains: (2,) k_p [1/s²], k_d [1/s] of the null-space motion (read for J > 3 only).

    Returns:
        (N (n, 6), b (n,)), n = FJ.
    """
    F, J = kappa.shape[0], kappa.shape[2]
    n = F * J
    omega = _t(v[n : n + 3])
    w2 = _dot(omega, omega)
    N = np.empty((n, 6))
    b = np.empty(n)
    rhs = np.zeros((3, 7))
    for k in range(3):
        rhs[k, k] = 1.0
    for i in range(F):
        x, y, z = r[i, 0], r[i, 1], r[i, 2]
        # [G_iᵀ | ω × (ω × r_i) − κ̇_i Θ̇_i] = [I | −[r_i]× | …]
        rhs[0, 4], rhs[0, 5] = z, -y
        rhs[1, 3], rhs[1, 5] = -z, x
        rhs[2, 3], rhs[2, 4] = y, -x
        wr = omega[0] * x + omega[1] * y + omega[2] * z
        for k in range(3):
            rhs[k, 6] = omega[k] * wr - r[i, k] * w2 - bias[i, k]
        K = kappa[i]
        lam2 = 0.0
        if max_damping > 0.0:
            sigma_min = _smallest_singular_value(K)
            lam2 = 0.0 if sigma_min >= threshold else max_damping**2 * (1.0 - (sigma_min / threshold) ** 2)
        rows = slice(J * i, J * i + J)
        if J > 3:  # one solve for the motion and the null-space projector's κ_i⁺ κ_i: [rhs | κ_i]
            both = K.T @ _solve(K @ K.T + lam2 * np.eye(3), np.concatenate((rhs, K), axis=1))
            N[rows] = both[:, :6]
            pull = null_gains[0] * (rest[rows] - q[rows]) - null_gains[1] * v[rows]
            b[rows] = both[:, 6] + (np.eye(J) - both[:, 7:]) @ pull
            continue
        if max_damping > 0.0:
            sol = K.T @ _solve(K @ K.T + lam2 * np.eye(3), rhs)
        else:
            sol = _solve(K, rhs)
        N[rows] = sol[:, :6]
        b[rows] = sol[:, 6]
    return N, b


@njit(cache=True, error_model="numpy")
def mapper_motion(x, X_PF, axis, X_MB, p_TipS, box, half_size, threshold, max_damping, rest, null_gains):
    """The analytic mapper's outputs at plant state x in one call: (N row-major (6n,), b (n,)) stacked, (7n,).

    The arguments after the state: :attr:`HandParameters.geometric`, then those of
    :func:`joint_motion` (ε, λ_max, the rest posture, the null-space gains).
    """
    n = X_PF.shape[0] * X_PF.shape[1]
    q, v = x[: n + 7], x[n + 7 :]
    R_WB, p_WB, a_W, o_W = finger_kinematics(q, X_PF, axis, X_MB)
    p_WC, _, r, kappa = grasp_contacts(q, R_WB, p_WB, a_W, o_W, p_TipS, box, half_size)
    N, b = joint_motion(v, kappa, r, contact_bias(v, a_W, o_W, p_WC), threshold, max_damping, q, rest, null_gains)
    out = np.empty(7 * n)
    out[: 6 * n] = N.ravel()
    out[6 * n :] = b
    return out


# -- dynamics ----------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def hand_inverse_dynamics(
    R_WB: np.ndarray, p_WB: np.ndarray, a_W: np.ndarray, o_W: np.ndarray, v: np.ndarray, vdot: np.ndarray,
    mass: np.ndarray, com: np.ndarray, inertia: np.ndarray, reflected_inertia: np.ndarray, gravity: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """M_h Θ̈_h + N_h(Θ, Θ̇) and the gravity torques, by recursive Newton–Euler.

    Each finger is a chain from the fixed palm; the object is a separate free body,
    so the hand rows of the plant's inverse dynamics at zero object acceleration are
    those of the hand alone. As Drake's ``CalcInverseDynamics`` (no gravity, no joint
    damping) and ``CalcGravityGeneralizedForces``.

    Args:
        R_WB: link rotations (:func:`finger_kinematics`).
        p_WB: link positions [m] (:func:`finger_kinematics`).
        a_W: joint axes in W (:func:`finger_kinematics`).
        o_W: joint origins in W [m] (:func:`finger_kinematics`).
        v: plant velocities (hand joint rates first) [rad/s].
        vdot: (n,) Θ̈_h [rad/s²].
        mass: (F, J) link masses [kg] (:class:`HandParameters`).
        com: (F, J, 3) link centres of mass [m] (:class:`HandParameters`).
        inertia: (F, J, 3, 3) link rotational inertias [kg m²] (:class:`HandParameters`).
        reflected_inertia: (F, J) rotor inertias at the joints [kg m²] (:class:`HandParameters`).
        gravity: (3,) gravity in W [m/s²].

    Returns:
        (inertial (n,), gravity_torque (n,)) [N m], n = FJ.
    """
    F, J = mass.shape[0], mass.shape[1]
    inertial = np.empty(F * J)
    gravity_torque = np.empty(F * J)
    g = _t(gravity)
    I_W = np.empty((3, 3))
    tmp = np.empty((3, 3))
    c = np.empty((J, 3))
    f = np.empty((J, 3))
    n = np.empty((J, 3))
    for i in range(F):
        omega = (0.0, 0.0, 0.0)
        omega_dot = (0.0, 0.0, 0.0)
        a_o = (0.0, 0.0, 0.0)  # acceleration of joint origin o_j (fixed on the palm for j = 0)
        for j in range(J):
            o = _t(o_W[i, j])
            if j > 0:
                d = _sub(o, _t(o_W[i, j - 1]))
                a_o = _add(a_o, _add(_cross(omega_dot, d), _cross(omega, _cross(omega, d))))
            a = _t(a_W[i, j])
            s = _scale(a, v[J * i + j])
            omega_dot = _add(_add(omega_dot, _scale(a, vdot[J * i + j])), _cross(omega, s))
            omega = _add(omega, s)
            R = R_WB[i, j]
            cj = _add(_t(p_WB[i, j]), _mv(R, _t(com[i, j])))
            _store(c[j], cj)
            dc = _sub(cj, o)
            a_c = _add(a_o, _add(_cross(omega_dot, dc), _cross(omega, _cross(omega, dc))))
            _mm(R, inertia[i, j], tmp)
            _mm(tmp, R.T, I_W)
            _store(f[j], _scale(a_c, mass[i, j]))
            _store(n[j], _add(_mv(I_W, omega_dot), _cross(omega, _mv(I_W, omega))))
        force = (0.0, 0.0, 0.0)  # on the links beyond joint j
        moment = (0.0, 0.0, 0.0)  # of those forces about o_j
        for j in range(J - 1, -1, -1):
            o = _t(o_W[i, j])
            if j < J - 1:
                moment = _add(moment, _cross(_sub(_t(o_W[i, j + 1]), o), force))
            moment = _add(moment, _add(_t(n[j]), _cross(_sub(_t(c[j]), o), _t(f[j]))))
            force = _add(force, _t(f[j]))
            weight = (0.0, 0.0, 0.0)
            for k in range(j, J):
                weight = _add(weight, _cross(_sub(_t(c[k]), o), _scale(g, mass[i, k])))
            a = _t(a_W[i, j])
            inertial[J * i + j] = _dot(a, moment) + reflected_inertia[i, j] * vdot[J * i + j]
            gravity_torque[J * i + j] = _dot(a, weight)
    return inertial, gravity_torque


# -- Eq. 11 ------------------------------------------------------------------------------
def terms(F: int, J: int, n: int | None = None) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """The terms of Eq. 11 for a hand of F fingers of J joint slots and n joints, in order, with their shapes.

    The contact forces have 3F components; the joints, n (by default FJ, every slot a
    joint: what :func:`eq11` returns; a hand of uneven fingers has fewer, and its
    controller drops the padding slots' rows). See
    :class:`cybhand_drake.systems.controller.ControlTerms`.
    """
    m, n = 3 * F, F * J if n is None else n
    return (
        ("pose_error", (6,)),
        ("twist_error", (6,)),
        ("object_acceleration", (6,)),
        ("joint_acceleration", (n,)),
        ("object_wrench", (6,)),
        ("grasp_map", (6, m)),
        ("pseudoinverse", (m, 6)),
        ("null_projector", (m, m)),
        ("internal_force", (m,)),
        ("fingertip_force", (m,)),
        ("finger_jacobians", (F, 3, J)),
        ("integral_next_base", (6 + m,)),
        ("integral_gain_transposed", (n, 6 + m)),
        ("torque", (n,)),
    )


@dataclass(frozen=True)
class TermLayout:
    """Where each term lies in :func:`eq11`'s output for a hand of F fingers of J joints.

    Attributes:
        slices: (name, shape, start, end) of each term, in :func:`terms` order.
        size: the output's size.
        torque: the slice of the joint torque τ_h (the last n).
        integral_base: the slice of the next integral's affine map's offset c (6 + 3F).
        integral_gain: the slice of its matrix Dᵀ (n × (6 + 3F)).
        object_acceleration: the slice of the commanded object acceleration ü_c (6: a, α).
    """

    slices: tuple
    size: int
    torque: slice
    integral_base: slice
    integral_gain: slice
    object_acceleration: slice


@functools.lru_cache(maxsize=None)
def term_layout(F: int, J: int, n: int | None = None) -> TermLayout:
    """The :class:`TermLayout` of :func:`terms` (of n = FJ joints, the compiled :func:`eq11` computes the same offsets)."""
    offsets = np.cumsum([0] + [int(np.prod(shape)) for _, shape in terms(F, J, n)])
    slices = tuple((name, shape, int(a), int(b)) for (name, shape), a, b in zip(terms(F, J, n), offsets[:-1], offsets[1:]))
    where = {name: slice(a, b) for name, _, a, b in slices}
    return TermLayout(slices, int(offsets[-1]), where["torque"], where["integral_next_base"], where["integral_gain_transposed"],
                      where["object_acceleration"])  # fmt: skip


@njit(cache=True)
def _term_offsets(F, J):
    """The offsets of :func:`terms`' terms (and the size, last) in :func:`eq11`'s output, compiled."""
    m, n = 3 * F, F * J
    sizes = np.array([6, 6, 6, n, 6, 6 * m, 6 * m, m * m, m, m, 3 * n, 6 + m, n * (6 + m), n])
    out = np.zeros(15, np.int64)
    for k in range(14):
        out[k + 1] = out[k] + sizes[k]
    return out


@njit(cache=True, error_model="numpy")
def _rpy_quaternion(rpy):
    """(w, x, y, z) of R = R_z(yaw) R_y(pitch) R_x(roll), as Drake's ``RollPitchYaw.ToQuaternion``."""
    cr, sr = np.cos(0.5 * rpy[0]), np.sin(0.5 * rpy[0])
    cp, sp = np.cos(0.5 * rpy[1]), np.sin(0.5 * rpy[1])
    cy, sy = np.cos(0.5 * rpy[2]), np.sin(0.5 * rpy[2])
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@njit(cache=True, error_model="numpy", inline="always")
def _quaternion_error(desired, actual):
    """e_R (3,) of (w, x, y, z) tuples: the float twin of :func:`cybhand_drake.grasp_math.quaternion_error`."""
    wd, xd, yd, zd = desired
    wa, xa, ya, za = actual
    s = 2.0 if wd * wa + (xd * xa + yd * ya + zd * za) >= 0.0 else -2.0
    return np.array(
        [
            s * (wa * xd - wd * xa - (yd * za - zd * ya)),
            s * (wa * yd - wd * ya - (zd * xa - xd * za)),
            s * (wa * zd - wd * za - (xd * ya - yd * xa)),
        ]
    )


@njit(cache=True)
def rpy_to_angular(rpy: np.ndarray, rpy_dot: np.ndarray, rpy_ddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-frame angular velocity and acceleration from roll-pitch-yaw rates.

    ω_W = E(rpy) rpẏ with E = [[cψ cθ, −sψ, 0], [sψ cθ, cψ, 0], [−sθ, 0, 1]] for
    rpy = (φ, θ, ψ), and α_W = E rpÿ + Ė rpẏ. Compiled for float; ``rpy_to_angular.py_func``
    is the same text for AutoDiffXd object arrays.

    Args:
        rpy: (3,) roll, pitch, yaw [rad].
        rpy_dot: (3,) their rates [rad/s].
        rpy_ddot: (3,) their accelerations [rad/s²].

    Returns:
        (ω_W (3,) [rad/s], α_W (3,) [rad/s²]).
    """
    p, y = rpy[1], rpy[2]
    rd, pd, yd = rpy_dot[0], rpy_dot[1], rpy_dot[2]
    rdd, pdd, ydd = rpy_ddot[0], rpy_ddot[1], rpy_ddot[2]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    # E and Ė written out row by row (Ė's last column is zero).
    omega = np.array([cy * cp * rd - sy * pd, sy * cp * rd + cy * pd, -sp * rd + yd])
    alpha = np.array(
        [
            cy * cp * rdd - sy * pdd + (-sy * yd * cp - cy * sp * pd) * rd - cy * yd * pd,
            sy * cp * rdd + cy * pdd + (cy * yd * cp - sy * sp * pd) * rd - sy * yd * pd,
            -sp * rdd + ydd - cp * pd * rd,
        ]
    )
    return omega, alpha


@njit(cache=True)
def network_features(x: np.ndarray, joint: bool, time_step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The state features s a network reads at plant state x, their rate ṡ, and the object twist.

    ``joint`` features: s = Θ_h, ṡ = Θ̇_h. Otherwise (the paper's Eq. 14 features)
    s = (p_WO, roll-pitch-yaw of R_WO, Θ̇_h Δt) and ṡ = (v_WO, rpẏ, 0): the rate of
    ΔΘ_{k−1} ≈ Θ̇_h Δt needs Θ̈_h, which the state does not hold, and is taken as zero.
    The angles are Drake's ``RollPitchYaw`` of the rotation (away from pitch ±π/2, to
    rounding), their rates ``CalcRpyDtFromAngularVelocityInParent`` of ω_WO. Compiled
    for float; ``network_features.py_func`` is the same text for AutoDiffXd object arrays.

    Args:
        x: plant state (nq + nv,) of a hand of n joints (nq = n + 7, nv = n + 6).
        joint: the ``joint`` feature set (else the Eq. 14 one).
        time_step: Δt of the training patterns [s] (Eq. 14 features only).

    Returns:
        (s, ṡ, u̇ = (v_WO [m/s], ω_WO [rad/s]) (6,)).
    """
    n = (x.shape[0] - 13) // 2
    q, v = x[: n + 7], x[n + 7 :]
    omega = v[n : n + 3]
    twist = np.concatenate((v[n + 3 : n + 6], omega))
    if joint:
        return q[:n].copy(), v[:n].copy(), twist
    w, a, b, c = q[n], q[n + 1], q[n + 2], q[n + 3]
    n2 = w * w + a * a + b * b + c * c
    r00, r10, r20 = 1 - 2 * (b * b + c * c) / n2, 2 * (a * b + w * c) / n2, 2 * (a * c - w * b) / n2
    r21, r22 = 2 * (b * c + w * a) / n2, 1 - 2 * (a * a + b * b) / n2
    roll, yaw = np.arctan2(r21, r22), np.arctan2(r10, r00)
    pitch = np.arctan2(-r20, np.sqrt((r00 * r00 + r10 * r10 + r21 * r21 + r22 * r22) / 2))
    sp, cp, sy, cy = np.sin(pitch), np.cos(pitch), np.sin(yaw), np.cos(yaw)
    turn = (cy * omega[0] + sy * omega[1]) / cp
    rates = np.array([turn, -sy * omega[0] + cy * omega[1], sp * turn + omega[2]])
    s = np.concatenate((q[n + 4 : n + 7], np.array([roll, pitch, yaw]), time_step * v[:n]))
    s_dot = np.concatenate((v[n + 3 : n + 6], rates, np.zeros(n)))
    return s, s_dot, twist


@njit(cache=True, error_model="numpy")
def _grasp_map(r):
    """G (6, 3F) of the lever arms r (F, 3): the compiled twin of :func:`cybhand_drake.grasp_math.grasp_map`."""
    F = r.shape[0]
    G = np.zeros((6, 3 * F))
    for i in range(F):
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        for k in range(3):
            G[k, 3 * i + k] = 1.0
        G[3, 3 * i + 1], G[3, 3 * i + 2] = -rz, ry
        G[4, 3 * i + 0], G[4, 3 * i + 2] = rz, -rx
        G[5, 3 * i + 0], G[5, 3 * i + 1] = -ry, rx
    return G


@njit(cache=True, error_model="numpy")
def eq11(
    x: np.ndarray, reference: np.ndarray, motion: np.ndarray, integral: np.ndarray,
    X_PF: np.ndarray, axis: np.ndarray, X_MB: np.ndarray, p_TipS: np.ndarray, box: bool, half_size: np.ndarray,
    mass: np.ndarray, com: np.ndarray, inertia: np.ndarray, reflected_inertia: np.ndarray, gravity: np.ndarray,
    object_inertia: np.ndarray, gains: np.ndarray, joint_damping: np.ndarray, period: float, held: np.ndarray,
    active: np.ndarray | None = None, load: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """Every term of the controller's Eq. 11 at one set of inputs, stacked as :func:`terms`.

    The float twin of :func:`cybhand_drake.systems.controller.eq11_terms`, which states
    the equations; a test checks that the two agree.

    Args:
        x: plant state (nq + nv,).
        reference: (18,) the desired pose u_d (position [m], roll-pitch-yaw [rad]) and
            its first and second time derivatives, stacked; the angular rates become
            ω_WO and α_WO here (:func:`rpy_to_angular`).
        motion: (7n,) a mapper's ``joint_motion``: N row-major, then the joint
            acceleration bias b (n = FJ joints).
        integral: (6 + 3F,) the controller's integral states.
        X_PF: (F, J, 4, 4) joint parent frames; with the five below, :attr:`HandParameters.geometric`.
        axis: (F, J, 3) joint axes (:class:`HandParameters`).
        X_MB: (F, J, 4, 4) link body frames (:class:`HandParameters`).
        p_TipS: (F, 3) fingertip sphere centres in the distal links [m] (:class:`HandParameters`).
        box: whether the object is a box (else a sphere).
        half_size: (3,) the object's half extents [m].
        mass: (F, J) link masses [kg]; with the five below, :attr:`HandParameters.inertial`.
        com: (F, J, 3) link centres of mass [m].
        inertia: (F, J, 3, 3) link rotational inertias [kg m²].
        reflected_inertia: (F, J) rotor inertias at the joints [kg m²].
        gravity: (3,) gravity in W [m/s²].
        object_inertia: (10,) the object's mass [kg] and rotational inertia about O [kg m²].
        gains: (21,) K_p, K_d, K_i (6 each), Z_i, squeeze force per finger [N], hold
            stiffness k_h [N/m].
        joint_damping: (n,) [N m s/rad].
        period: the integral states' update period h [s].
        held: (F, 3) the contact points in O that the hold term keeps [m]
            (:func:`cybhand_drake.grasp_math.hold_force`).
        active: None (every finger grasps), or (F,) 1 for a finger in the grasp and 0
            for one out of it: G, G⁺ and P_η are then those of the fingers in it (a
            finger out has zero columns in G, zero rows in G⁺ and zero rows and columns
            in P_η), and its force φ_i and torque τ_i are zero.
        load: None (the model's object), or (4,) an identified mass m [kg] and first
            moment m c_O [kg m] (centre of mass in O): F_b's force is m (a − g) and its
            moment gains (R_WO m c_O) × (a − g).

    Returns:
        the terms of :func:`terms` (:func:`term_layout` of F, J), each flattened row-major.
    """
    F, J = X_PF.shape[0], X_PF.shape[1]
    n, m = F * J, 3 * F
    (_E, _EDOT, _UDDOT, _QDDOT, _WRENCH, _G, _GPINV, _P, _PHICD, _PHI, _KAPPA, _IBASE, _IGAIN, _TAU, _SIZE) = _term_offsets(F, J)
    out = np.empty(_SIZE)
    q, v = x[: n + 7], x[n + 7 :]
    u_d, u_dot_d, u_ddot_d = reference[:6], reference[6:12], reference[12:18]
    R_WB, p_WB, a_W, o_W = finger_kinematics(q, X_PF, axis, X_MB)
    _, n_W, r, kappa = grasp_contacts(q, R_WB, p_WB, a_W, o_W, p_TipS, box, half_size)

    # Grasp map, pseudo-inverse G⁺ = Gᵀ (G Gᵀ)⁻¹, null-space projector, commanded squeeze.
    G = _grasp_map(r)
    if active is not None:
        for i in range(F):
            if active[i] < 0.5:
                G[:, 3 * i : 3 * i + 3] = 0.0
    G_pinv = _solve(G @ G.T, G).T.copy()
    P = np.eye(m) - G_pinv @ G
    if active is not None:
        for i in range(F):
            if active[i] < 0.5:
                P[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = 0.0
    squeeze, stiffness = gains[19], gains[20]
    quat = q[n : n + 4]
    R = np.empty((3, 3))
    quaternion_rotation(quat, R)
    pushed = -squeeze * n_W.ravel()
    if stiffness > 0.0:  # the hold term: each contact pushed back towards its place on the object
        for i in range(F):
            d = R.T @ r[i] - held[i]
            n_O = R.T @ n_W[i]
            d = d - (d @ n_O) * n_O
            pushed[3 * i : 3 * i + 3] -= stiffness * (R @ d)
    phi_cd = P @ pushed

    # Pose and twist errors; the rotation error is the quaternion error of grasp_math.
    norm = np.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    wa, xa, ya, za = quat[0] / norm, quat[1] / norm, quat[2] / norm, quat[3] / norm
    e = np.empty(6)
    e[:3] = u_d[:3] - q[n + 4 : n + 7]
    e[3:] = _quaternion_error(_rpy_quaternion(u_d[3:]), (wa, xa, ya, za))
    omega_d, alpha_d = rpy_to_angular(u_d[3:], u_dot_d[3:], u_ddot_d[3:])
    e_dot = np.empty(6)
    e_dot[:3] = u_dot_d[:3] - v[n + 3 : n + 6]
    e_dot[3:] = omega_d - v[n : n + 3]

    u_ddot = np.empty(6)
    u_ddot[:3] = u_ddot_d[:3]
    u_ddot[3:] = alpha_d
    u_ddot += gains[:6] * e + gains[6:12] * e_dot + gains[12:18] * integral[:6]
    q_ddot = motion[: 6 * n].reshape(n, 6) @ u_ddot + motion[6 * n :]
    I_W = R @ object_inertia[1:].reshape(3, 3) @ R.T
    omega = _t(v[n : n + 3])
    wrench = np.empty(6)
    object_mass = object_inertia[0] if load is None else load[0]
    for k in range(3):
        wrench[k] = object_mass * (u_ddot[k] - gravity[k])
    _store(wrench[3:], _add(_mv(I_W, _t(u_ddot[3:])), _cross(omega, _mv(I_W, omega))))
    if load is not None:
        lever = _cross(_mv(R, (load[1], load[2], load[3])), _sub(_t(u_ddot[:3]), _t(gravity)))
        _store(wrench[3:], _add(_t(wrench[3:]), lever))
    phi = G_pinv @ wrench + phi_cd + gains[18] * integral[6:]

    inertial, gravity_torque = hand_inverse_dynamics(
        R_WB, p_WB, a_W, o_W, v, q_ddot, mass, com, inertia, reflected_inertia, gravity
    )
    tau = inertial - gravity_torque + joint_damping * v[:n]
    for i in range(F):  # κ_iᵀ φ_i, finger by finger
        for j in range(J):
            tau[J * i + j] += kappa[i, 0, j] * phi[3 * i] + kappa[i, 1, j] * phi[3 * i + 1] + kappa[i, 2, j] * phi[3 * i + 2]
    if active is not None:
        for i in range(F):
            if active[i] < 0.5:
                phi[3 * i : 3 * i + 3] = 0.0
                tau[J * i : J * i + J] = 0.0

    out[_E:_EDOT] = e
    out[_EDOT:_UDDOT] = e_dot
    out[_UDDOT:_QDDOT] = u_ddot
    out[_QDDOT:_WRENCH] = q_ddot
    out[_WRENCH:_G] = wrench
    out[_G:_GPINV] = G.ravel()
    out[_GPINV:_P] = G_pinv.ravel()
    out[_P:_PHICD] = P.ravel()
    out[_PHICD:_PHI] = phi_cd
    out[_PHI:_KAPPA] = phi
    out[_KAPPA:_IBASE] = kappa.ravel()
    base, gain_T = _integral_next(integral, e, phi_cd, P, kappa, period)
    out[_IBASE:_IGAIN] = base
    out[_IGAIN:_TAU] = gain_T.ravel()
    out[_TAU:_SIZE] = tau
    return out


@njit(cache=True, error_model="numpy")
def _integral_next(integral, e, phi_cd, P, kappa, period):
    """The integral states one period on, as an affine map of the measured contact torques τ_c.

    ∫ₙ₊₁ = ∫ₙ + h (e, φ_cd − P_η φ_m) with φ_m,i = −(κ_iᵀ)⁺ τ_c,i (:func:`contact_forces`),
    so ∫ₙ₊₁ = c + D τ_c with c = ∫ₙ + h (e, φ_cd) and D = h [0; P_η blockdiag((κ_iᵀ)⁺)].

    Returns:
        (c (6 + 3F,), Dᵀ (n, 6 + 3F)): Dᵀ row-major is D column-major, as Drake's
        ``LinearTransformDensity`` reads its matrix input.
    """
    F, J = kappa.shape[0], kappa.shape[2]
    m = 3 * F
    base = np.empty(6 + m)
    gain_T = np.empty((F * J, 6 + m))
    for k in range(6):
        base[k] = integral[k] + period * e[k]
    for i in range(m):
        base[6 + i] = integral[6 + i] + period * phi_cd[i]
    gain_T[:, :6] = 0.0
    for f in range(F):
        inverse_T = _transposed_inverse(kappa[f])
        for c in range(J):
            for i in range(m):
                gain_T[J * f + c, 6 + i] = period * (
                    P[i, 3 * f] * inverse_T[0, c] + P[i, 3 * f + 1] * inverse_T[1, c] + P[i, 3 * f + 2] * inverse_T[2, c]
                )
    return base, gain_T


@njit(cache=True, error_model="numpy")
def _transposed_inverse(K):
    """(κᵀ)⁺ (3, J) of a finger Jacobian κ (3, J): κ⁻ᵀ for J = 3, (κ κᵀ)⁻¹ κ (the least-squares force) for more."""
    if K.shape[1] == 3:
        return _solve(K.T.copy(), np.eye(3))
    return _solve(K @ K.T, K.copy())


@njit(cache=True, error_model="numpy")
def contact_forces(kappa: np.ndarray, contact_torque: np.ndarray) -> np.ndarray:
    """The force each fingertip applies to the object, from the joint torques its contact causes.

    With one contact per fingertip, the torque the contact force f_i on fingertip i
    causes is τ_c,i = κ_iᵀ f_i (κ_i at the contact point), so the force on the object
    is φ_i = −f_i = −κ_i⁻ᵀ τ_c,i: what a hand with joint torque sensing measures (for a
    finger of more than three joints, the least-squares −(κ_i κ_iᵀ)⁻¹ κ_i τ_c,i).

    Args:
        kappa: (F, 3, J) finger Jacobians κ_i [m/rad].
        contact_torque: (n,) τ_c [N m].

    Returns:
        (3F,) φ, the fingertips' forces on the object in W [N].
    """
    F, J = kappa.shape[0], kappa.shape[2]
    out = np.empty(3 * F)
    tau = np.empty((J, 1))
    for i in range(F):
        for j in range(J):
            tau[j, 0] = -contact_torque[J * i + j]
        if J == 3:
            out[3 * i : 3 * i + 3] = _solve(kappa[i].T.copy(), tau)[:, 0]
        else:
            out[3 * i : 3 * i + 3] = (_transposed_inverse(kappa[i]) @ tau)[:, 0]
    return out


@njit(cache=True, error_model="numpy")
def object_twist_from_joints(
    q: np.ndarray, joint_rates: np.ndarray,
    X_PF: np.ndarray, axis: np.ndarray, X_MB: np.ndarray, p_TipS: np.ndarray, box: bool, half_size: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The object's twist that the fingertip contacts' motion implies, u̇ = (G Gᵀ)⁻¹ G κ_h Θ̇.

    With no slip each contact point moves with the object, κ_i Θ̇_i = v_WO + ω_WO × r_i;
    this is its least-squares solution over the contacts (the float twin of
    :meth:`cybhand_drake.systems.sensing.FingertipPoseEstimator.twist`'s Drake path).

    Args:
        q: plant positions (the hand's joint angles and the object's pose as estimated).
        joint_rates: (n,) Θ̇_h [rad/s].
        X_PF: (F, J, 4, 4) joint parent frames; with the five below, :attr:`HandParameters.geometric`.
        axis: (F, J, 3) joint axes (:class:`HandParameters`).
        X_MB: (F, J, 4, 4) link body frames (:class:`HandParameters`).
        p_TipS: (F, 3) fingertip sphere centres in the distal links [m] (:class:`HandParameters`).
        box: whether the object is a box (else a sphere).
        half_size: (3,) the object's half extents [m].

    Returns:
        (6,) (ω_WO [rad/s], v_WO [m/s]), the plant's velocity order.
    """
    R_WB, p_WB, a_W, o_W = finger_kinematics(q, X_PF, axis, X_MB)
    _, _, r, kappa = grasp_contacts(q, R_WB, p_WB, a_W, o_W, p_TipS, box, half_size)
    G = _grasp_map(r)
    F, J = kappa.shape[0], kappa.shape[2]
    v_C = np.empty(3 * F)
    for i in range(F):
        for k in range(3):
            total = kappa[i, k, 0] * joint_rates[J * i]
            for j in range(1, J):
                total += kappa[i, k, j] * joint_rates[J * i + j]
            v_C[3 * i + k] = total
    u_dot = _solve(G @ G.T, (G @ v_C).reshape(6, 1))[:, 0]
    out = np.empty(6)
    out[:3] = u_dot[3:]
    out[3:] = u_dot[:3]
    return out


@njit(cache=True, error_model="numpy")
def estimator_motion(
    q_rest: np.ndarray, angles: np.ndarray, rates: np.ndarray, pose: np.ndarray,
    X_PF: np.ndarray, axis: np.ndarray, X_MB: np.ndarray, p_TipS: np.ndarray, box: bool, half_size: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The fingertip pose estimator's output: its pose, then the twist the measured joint motion implies there.

    The float twin of :class:`cybhand_drake.systems.sensing.FingertipPoseEstimator`'s
    Drake path (a test checks that the two agree).

    Args:
        q_rest: (F J + 7,) plant positions in the hand's joint slots
            (``HandModel.padded``) the estimate fills in: the joint angles replaced by
            ``angles``, the object's pose by ``pose``.
        angles: (F J,) measured joint angles [rad], in the joint slots.
        rates: (F J,) measured Θ̇_h [rad/s], in the joint slots.
        pose: (7,) the estimated pose: w x y z, p_WO [m].
        X_PF: (F, J, 4, 4) joint parent frames; with the five below, :attr:`HandParameters.geometric`.
        axis: (F, J, 3) joint axes (:class:`HandParameters`).
        X_MB: (F, J, 4, 4) link body frames (:class:`HandParameters`).
        p_TipS: (F, 3) fingertip sphere centres in the distal links [m] (:class:`HandParameters`).
        box: whether the object is a box (else a sphere).
        half_size: (3,) the object's half extents [m].

    Returns:
        (13,) the pose (7), then (ω_WO [rad/s], v_WO [m/s]) (:func:`object_twist_from_joints`).
    """
    n = angles.shape[0]
    q = q_rest.copy()
    q[:n] = angles
    q[n : n + 4] = pose[:4]
    q[n + 4 : n + 7] = pose[4:7]
    out = np.empty(13)
    out[:7] = pose
    out[7:] = object_twist_from_joints(q, rates, X_PF, axis, X_MB, p_TipS, box, half_size)
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _quaternion_product(a, b):
    """a ⊗ b of (w, x, y, z) quaternions: the float twin of :func:`cybhand_drake.grasp_math.quaternion_product`."""
    return np.array(
        [
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ]
    )


@njit(cache=True, error_model="numpy", inline="always")
def _small_rotation(theta):
    """normalise(1, θ/2): the float twin of :func:`cybhand_drake.grasp_math.small_rotation_quaternion`."""
    q = np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
    return q / np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


@njit(cache=True, error_model="numpy")
def estimator_update(memory: np.ndarray, twist: np.ndarray, period: float, gain: float, frame: np.ndarray) -> np.ndarray:
    """The fingertip pose estimator's state one control period on.

    The float twin of :class:`cybhand_drake.systems.sensing.FingertipPoseEstimator`'s
    update, which states it: the pose integrates the twist, p ← p + h v,
    q ← exp(h ω) ⊗ q; with a camera (gain > 0) a frame newer than the last one used
    moves it a share ``gain`` towards the frame, from the estimate recorded with it.

    Args:
        memory: (8,) the pose estimate (w x y z, p_WO [m]) and the time of the last frame used [s].
        twist: (6,) (ω_WO [rad/s], v_WO [m/s]).
        period: h [s].
        gain: the camera's share (0: no camera).
        frame: (15,) the camera's frame (pose, the estimate recorded with it, its time [s]); read only with a camera.

    Returns:
        (8,) the memory after the update.
    """
    quaternion = _quaternion_product(_small_rotation(period * twist[:3]), memory[:4])
    position = memory[4:7] + period * twist[3:]
    last = memory[7]
    if gain > 0 and frame[14] > last:
        position = position + gain * (frame[4:7] - frame[11:14])
        correction = _quaternion_error((frame[0], frame[1], frame[2], frame[3]), (frame[7], frame[8], frame[9], frame[10]))
        quaternion = _quaternion_product(_small_rotation(gain * correction), quaternion)
        last = frame[14]
    norm = np.sqrt(quaternion[0] ** 2 + quaternion[1] ** 2 + quaternion[2] ** 2 + quaternion[3] ** 2)
    out = np.empty(8)
    out[:4] = quaternion / norm
    out[4:7] = position
    out[7] = last
    return out
