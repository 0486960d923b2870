"""Inverse dynamics of the hand in the kernels: M_h Θ̈ + N_h and the gravity torques C_h, finger by finger."""

from __future__ import annotations

import numpy as np
from numba import njit

from cybhand_drake.kernels.linalg import _add, _cross, _dot, _mm, _mv, _scale, _store, _sub, _t

__all__ = ["hand_inverse_dynamics"]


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
