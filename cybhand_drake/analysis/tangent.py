"""The tangent coordinates ξ of a closed loop's discrete state, about an operating point x*.

ξ has one coordinate fewer than x: the object's quaternion is replaced by a small
rotation δθ_WO (:func:`tangent_to_state` and :func:`state_to_tangent` map between them,
exactly inverse), so that a linear model of the loop (:mod:`cybhand_drake.analysis.linearize`,
whose module docstring lays ξ out) has no constraint in its state.
"""

from __future__ import annotations

import numpy as np

from cybhand_drake.diagram import ClosedLoop
from cybhand_drake.grasp_math import quaternion_product, small_rotation_quaternion
from cybhand_drake.systems.mapper import analytic_joint_motion

__all__ = ["tangent_blocks", "tangent_to_state", "state_to_tangent", "grasp_perturbation", "tangent_names"]


def tangent_blocks(n: int, F: int) -> dict[str, slice]:
    """Blocks of the tangent coordinates ξ (2n + 3F + 18,) of a hand of n joints and F fingers.

    The plant's state layout is checked by HandModel.
    """
    return {
        "joint_angles": slice(0, n),  # Θ_h [rad]
        "object_rotation": slice(n, n + 3),  # δθ_WO [rad]
        "object_position": slice(n + 3, n + 6),  # p_WO [m]
        "joint_rates": slice(n + 6, 2 * n + 6),  # Θ̇_h [rad/s]
        "object_angular_velocity": slice(2 * n + 6, 2 * n + 9),  # ω_WO [rad/s]
        "object_velocity": slice(2 * n + 9, 2 * n + 12),  # v_WO [m/s]
        "pose_integral": slice(2 * n + 12, 2 * n + 18),  # ∫e dt [m s, rad s]
        "force_integral": slice(2 * n + 18, 2 * n + 18 + 3 * F),  # ∫(φ_cd − P_η φ_m) dt [N s]
    }


def _conjugate(q):
    return np.concatenate([[q[0]], -np.asarray(q[1:])])


def _layout(loop: ClosedLoop, nx: int):
    """(quaternion indices in x, indices of the other blocks in x, the same blocks' indices in ξ)."""
    hand = loop.hand
    quat = hand.object_quaternion_q
    in_x = np.r_[hand.hand_q, hand.object_position_q, hand.nq + np.arange(nx - hand.nq)]
    theta = np.arange(nx - 1)[tangent_blocks(hand.n, hand.F)["object_rotation"]]
    in_xi = np.delete(np.arange(nx - 1), theta)
    return quat, in_x, in_xi, theta


def tangent_to_state(loop: ClosedLoop, x_star: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """x = φ(ξ): the discrete state at tangent coordinates ξ (a displacement from x*).

    Args:
        x_star: (2n + 3F + 19,) the operating point's discrete state (float).
        xi: (2n + 3F + 18,) tangent displacement (float or AutoDiffXd), laid out as in the module
            docstring; ξ = 0 gives x*.

    Returns:
        (2n + 3F + 19,) discrete state, in ξ's scalar type.
    """
    x_star = np.asarray(x_star, float)
    quat, in_x, in_xi, theta = _layout(loop, len(x_star))
    x = np.array(x_star, dtype=np.asarray(xi).dtype)
    x[in_x] = x_star[in_x] + xi[in_xi]
    x[quat] = quaternion_product(small_rotation_quaternion(xi[theta]), x_star[quat])
    return x


def state_to_tangent(loop: ClosedLoop, x_star, x) -> np.ndarray:
    """ξ = φ⁻¹(x): tangent coordinates of a discrete state x about x* (inverse of :func:`tangent_to_state`).

    The quaternion's norm drops out, so unnormalised quaternions map consistently.

    Returns:
        (2n + 3F + 18,) in x's scalar type.
    """
    x_star = np.asarray(x_star, float)
    quat, in_x, in_xi, theta = _layout(loop, len(x_star))
    xi = np.zeros(len(x_star) - 1, dtype=np.asarray(x).dtype)
    xi[in_xi] = x[in_x] - x_star[in_x]
    e = quaternion_product(x[quat], _conjugate(x_star[quat]))
    xi[theta] = 2 * e[1:] / e[0]
    return xi


def grasp_perturbation(loop: ClosedLoop, x_star: np.ndarray, dp_WO: np.ndarray, dtheta_WO: np.ndarray) -> np.ndarray:
    """Tangent displacement that moves the held object, fingers following without slip.

    The object is displaced by δp, δθ and the hand joints by Θ_h = N δu with
    N = κ_h⁻¹ Gᵀ at x* (Eq. 4), so the contacts keep their penetration to first
    order; displacing the object alone would push it through the fingertips (the
    penetration at rest is tens of µm) and leave the linear regime at once.

    Args:
        x_star: (2n + 3F + 19,) operating point.
        dp_WO: (3,) object position change in W [m].
        dtheta_WO: (3,) object rotation change in W [rad].

    Returns:
        (2n + 3F + 18,) tangent displacement ξ.
    """
    hand = loop.hand
    x_plant = np.asarray(x_star, float)[: hand.nq + hand.nv]
    context = hand.plant.CreateDefaultContext()
    hand.plant.SetPositionsAndVelocities(context, x_plant)
    N, _ = analytic_joint_motion(hand, context, x_plant)
    xi = np.zeros(len(x_star) - 1)
    blocks = tangent_blocks(hand.n, hand.F)
    xi[blocks["joint_angles"]] = N @ np.r_[dp_WO, dtheta_WO]
    xi[blocks["object_rotation"]] = dtheta_WO
    xi[blocks["object_position"]] = dp_WO
    return xi


def tangent_names(loop: ClosedLoop) -> list[str]:
    """Names with units of the tangent coordinates (2n + 3F + 18, then the sensors' and actuators' states), for tables and mode reports."""
    joints = loop.hand.joint_names
    fingers = loop.hand.fingers
    return (
        [f"q_{n} [rad]" for n in joints]
        + [f"dtheta_WO_{a} [rad]" for a in "xyz"]
        + [f"p_WO_{a} [m]" for a in "xyz"]
        + [f"qdot_{n} [rad/s]" for n in joints]
        + [f"w_WO_{a} [rad/s]" for a in "xyz"]
        + [f"v_WO_{a} [m/s]" for a in "xyz"]
        + [f"int_e_{a} [m*s]" for a in "xyz"]
        + [f"int_e_{a} [rad*s]" for a in ("roll", "pitch", "yaw")]
        + [f"int_phi_{f}_{a} [N*s]" for f in fingers for a in "xyz"]
        + _other_state_names(loop)
    )


def _other_state_names(loop: ClosedLoop) -> list[str]:
    """Names of the discrete states after the plant's and the controller's: "system[i]", in diagram order."""
    names = []
    context = loop.diagram.CreateDefaultContext()
    for system in loop.diagram.GetSystems():
        if system is loop.plant or system is loop.integral:
            continue
        own = system.GetMyContextFromRoot(context)
        for group in range(own.num_discrete_state_groups()):
            names += [f"{system.get_name()}[{i}]" for i in range(own.get_discrete_state(group).size())]
    return names
