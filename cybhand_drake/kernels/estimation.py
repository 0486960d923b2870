"""The pose estimator's kernels: the object's twist from the fingertips' motion, the estimator's output and its update."""

from __future__ import annotations

import numpy as np
from numba import njit

from cybhand_drake.kernels.linalg import _quaternion_error, _quaternion_product, _small_rotation, _solve
from cybhand_drake.kernels.kinematics import _grasp_map, finger_kinematics, grasp_contacts

__all__ = ["object_twist_from_joints", "estimator_motion", "estimator_update"]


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
