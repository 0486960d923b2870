"""The state features a neural mapper's network reads, in the kernels."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["network_features"]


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
