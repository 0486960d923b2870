"""Kinematics of the kernels: each finger's link poses, the contacts and the Jacobians κ_i, the contact points' bias acceleration, the mapper's N = κ_h⁻¹ Gᵀ and b, and the grasp map G."""

from __future__ import annotations

import numpy as np
from numba import njit

from cybhand_drake.kernels.linalg import _add, _cross, _dot, _mm, _mtv, _mv, _scale, _smallest_singular_value, _solve, _store, _sub, _t, _translation, quaternion_rotation

__all__ = ["finger_kinematics", "grasp_contacts", "contact_bias", "joint_motion", "mapper_motion"]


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
