"""Placing the grasp: fingertip targets on the object, finger inverse kinematics, reach checks.

The grasp puts fingertip i on the object surface where the ray from the object's
centre towards finger i's first joint (or at the azimuth the hand's description gives
it; elevation from the config or the description) leaves it, pressed in by the penetration that carries the commanded
squeeze at the pair's contact stiffness. Contacts are fixed in the object frame, so
moving the object moves the targets rigidly with it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context

from cybhand_drake.errors import GraspError
from cybhand_drake.hand import HandModel, tip_spheres
from cybhand_drake.hands import HandDescription, finger_chains

__all__ = ["Grasp", "GraspLayout", "contact_centres", "directions", "place_grasp", "solve_fingers", "check_reachable", "place_fingers"]

@dataclass(frozen=True)
class GraspLayout:
    """Where the object rests and where each fingertip touches it (a hand description's ``grasp:`` section).

    Attributes:
        object_position: p_WO at rest, in W [m].
        contact_azimuth: (F,) each contact's direction from the object's centre in W's xy-plane [rad].
        contact_elevation: (F,) its angle above the object's horizontal mid-plane [rad].
        joint_guess: each finger's joint angles seeding its inverse kinematics, palm to tip [rad].
    """

    object_position: tuple[float, float, float]
    contact_azimuth: tuple[float, ...]
    contact_elevation: tuple[float, ...]
    joint_guess: tuple[tuple[float, ...], ...]

    def directions(self) -> np.ndarray:
        """(F, 3) unit directions in W from the object's centre to the contacts."""
        return directions(np.asarray(self.contact_azimuth, float), np.asarray(self.contact_elevation, float))


def directions(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """(F, 3) unit directions in W from azimuths and elevations [rad]."""
    return np.stack([np.cos(azimuth) * np.cos(elevation), np.sin(azimuth) * np.cos(elevation), np.sin(elevation)], axis=1)


@dataclass(frozen=True)
class Grasp:
    """An initial grasp at rest.

    Attributes:
        X_WO: object pose in the world.
        p_OS: (F, 3) fingertip sphere centres in the object frame O [m].
        q_hand: (n,) hand joint angles [rad].
        q: (nq,) full plant positions (hand, object quaternion, object position).
    """

    X_WO: RigidTransform
    p_OS: np.ndarray
    q_hand: np.ndarray
    q: np.ndarray


def contact_centres(hand: HandModel, R_WO: np.ndarray, directions_W: np.ndarray, squeeze: float) -> np.ndarray:
    """(m, 3) fingertip sphere centres in O that touch the object along directions from its centre [m].

    Each centre sits on the outward normal at the point where the ray from O's origin
    along the direction leaves the object, pressed in by the penetration that carries
    the squeeze at the pair's contact stiffness.

    Args:
        hand: a HandModel; R_WO: (3, 3) the object's orientation in W.
        directions_W: (m, 3) unit directions in W; squeeze: S per finger [N].
    """
    geometry = hand.geometry
    p_OC, n_O = geometry.surface_point_towards(np.asarray(directions_W) @ np.asarray(R_WO))  # rows R_WOᵀ d_W
    return p_OC + (geometry.tip_radius - squeeze / geometry.stiffness) * n_O


def place_grasp(hand: HandModel, context: Context, layout: GraspLayout, squeeze: float, singular_sigma: float,
                rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Grasp:
    """Joint angles that put every fingertip on the object where a layout says.

    Args:
        hand: a float HandModel.
        context: a context of ``hand.plant`` (its positions are overwritten).
        layout: the object's rest position, the contact directions and the joint guesses.
        squeeze: S per finger [N]; singular_sigma: the smallest accepted σ_min [m/rad].
        rpy: object roll, pitch, yaw at rest [rad].

    Raises:
        GraspError: a finger cannot reach its contact within its joint limits, or two
            fingertips would overlap.
    """
    for finger, g, count in zip(hand.fingers, layout.joint_guess, hand.joint_counts):
        if len(g) != count:
            raise GraspError(f"grasp.joint_guess has {len(g)} angles for finger {finger!r} of hand {hand.description.name!r}, which has {count} joints")
    guess = np.concatenate(layout.joint_guess).astype(float)
    X_WO = RigidTransform(RollPitchYaw(rpy), np.asarray(layout.object_position, float))
    p_OS = contact_centres(hand, X_WO.rotation().matrix(), layout.directions(), squeeze)
    _check_fingertips_apart(hand, p_OS)
    q_hand = solve_fingers(hand, context, X_WO, p_OS, guess, singular_sigma)
    return Grasp(X_WO=X_WO, p_OS=p_OS, q_hand=q_hand, q=full_positions(hand, q_hand, X_WO))


def _check_fingertips_apart(hand: HandModel, p_OS: np.ndarray) -> None:
    """Refuse a grasp whose fingertip spheres overlap: the controller models fingertip–object contacts only.

    The spheres keep their places in O along any trajectory, so the grasp decides it.

    Raises:
        GraspError: naming the first pair of fingers whose spheres overlap, and by how much.
    """
    gap = 2 * hand.geometry.tip_radius
    for i in range(hand.F):
        for j in range(i + 1, hand.F):
            distance = float(np.linalg.norm(p_OS[i] - p_OS[j]))
            if distance < gap:
                raise GraspError(f"the fingertips of {hand.fingers[i]} and {hand.fingers[j]} overlap by {(gap - distance) * 1e3:.2f} mm "
                                 f"on this object; a larger object or another contact placement keeps them apart")  # fmt: skip


def full_positions(hand: HandModel, q_hand, X_WO: RigidTransform) -> np.ndarray:
    """Plant positions (nq,) from hand joint angles and the object pose."""
    q = np.zeros(hand.nq)
    q[hand.hand_q] = q_hand
    q[hand.object_quaternion_q] = X_WO.rotation().ToQuaternion().wxyz()
    q[hand.object_position_q] = X_WO.translation()
    return q


def solve_fingers(
    hand: HandModel, context: Context, X_WO: RigidTransform, p_OS: np.ndarray, q_guess: np.ndarray, singular_sigma: float,
    tol: float = 1e-9, max_iter: int = 50,
) -> np.ndarray:
    """Inverse kinematics of the fingers: fingertip centres S_i at X_WO · p_OS_i.

    Newton's method (least squares) on each finger's 3 × J Jacobian (the fingers are independent).

    Args:
        hand: a float HandModel.
        context: a context of ``hand.plant`` (its positions are overwritten).
        X_WO: object pose.
        p_OS: (F, 3) target sphere centres in O [m].
        q_guess: (n,) starting joint angles [rad].
        singular_sigma: the smallest singular value of a finger Jacobian accepted at the
            solution (``grasp.singular_sigma``) [m/rad].
        tol: the largest distance left between a sphere centre and its target [m].
        max_iter: Newton steps per finger at most.

    Returns:
        (n,) joint angles [rad].

    Raises:
        GraspError: a finger does not converge, leaves its joint limits, or ends singular.
    """
    plant = hand.plant
    q = np.array(q_guess, float)
    targets = np.array([X_WO.multiply(p) for p in p_OS])
    positions = plant.GetPositions(context).copy()
    for i, (frame, cols, target) in enumerate(zip(hand.tip_frames, hand.finger_v, targets)):
        for _ in range(max_iter):
            positions[hand.hand_q] = q
            plant.SetPositions(context, positions)
            err = target - plant.CalcPointsPositions(context, frame, hand.geometry.p_TipS[i], hand.world_frame)[:, 0]
            if np.linalg.norm(err) < tol:
                break
            J = hand.finger_jacobians(context, _sphere_centres(hand))[i, :, hand.J - len(cols) :]  # (its joints' columns)
            step = np.linalg.lstsq(J, err, rcond=None)[0]
            q[cols] += np.clip(step, -0.3, 0.3)
        else:
            raise GraspError(
                f"{hand.fingers[i]} cannot reach its contact at {np.round(target, 4).tolist()} m "
                f"(residual {np.linalg.norm(err) * 1e3:.2f} mm)"
            )
        lo, hi = hand.joint_lower[cols], hand.joint_upper[cols]
        if np.any(q[cols] < lo) or np.any(q[cols] > hi):
            bad = [hand.joint_names[c] for k, c in enumerate(cols) if not lo[k] <= q[c] <= hi[k]]
            raise GraspError(f"{hand.fingers[i]} needs {bad} beyond the joint limits to reach its contact")
    positions[hand.hand_q] = q
    plant.SetPositions(context, positions)
    for finger, sigma in zip(hand.fingers, min_singular_values(hand, context)):
        if sigma < singular_sigma:
            raise GraspError(f"{finger} reaches its contact only in a singular posture (σ_min {sigma:.1e} m/rad)")
    return q


def check_reachable(hand: HandModel, context: Context, grasp: Grasp, poses: Iterable[RigidTransform],
                    times: Sequence[float], singular_sigma: float) -> np.ndarray:
    """Check that the fingers can follow the object through a sequence of poses.

    Args:
        hand: a float HandModel.
        context: a context of ``hand.plant`` (its positions are overwritten).
        grasp: the initial grasp (its fingertip placement is kept fixed in O).
        poses: iterable of RigidTransform X_WO along the trajectory.
        times: matching times [s], for the message.
        singular_sigma: the smallest singular value of a finger Jacobian accepted at
            every pose (``grasp.singular_sigma``) [m/rad].

    Returns:
        (len(poses), F) smallest singular value of each finger Jacobian [m/rad].

    Raises:
        GraspError: naming the first time at which a finger cannot follow.
    """
    q = grasp.q_hand
    sigmas = []
    for t, X_WO in zip(times, poses):
        try:
            q = solve_fingers(hand, context, X_WO, grasp.p_OS, q, singular_sigma)
        except GraspError as err:
            raise GraspError(f"trajectory unreachable at t = {t:.2f} s: {err}") from None
        sigmas.append(min_singular_values(hand, context))
    return np.array(sigmas)


def min_singular_values(hand: HandModel, context) -> np.ndarray:
    """(F,) smallest singular value of each fingertip-centre Jacobian at ``context`` [m/rad]."""
    return np.linalg.svd(hand.finger_jacobians(context, _sphere_centres(hand)), compute_uv=False)[:, -1]


def _sphere_centres(hand: HandModel) -> np.ndarray:
    """(F, 3) fingertip sphere centres S_i in their distal-link frames [m]."""
    return hand.geometry.p_TipS


def place_fingers(plant: MultibodyPlant, scene_graph: SceneGraph, grasp: Grasp, hand: HandDescription,
                  tol: float = 1e-10, max_iter: int = 50) -> np.ndarray:
    """The simulated plant's positions (nq,) that put its own fingertip centres where the grasp wants them.

    A perturbed plant (other link lengths) starts from the grasp the controller planned
    on its nominal model, as a real hand closes on the object: the object at the
    grasp's pose, and each finger of the simulated plant solved (Newton on its 3 × J
    Jacobian) so that its sphere centre, wherever that sphere sits on its distal link,
    is at the planned centre X_WO · p_OS_i, with the planned squeeze's penetration.

    Args:
        plant: the simulated plant.
        scene_graph: its SceneGraph.
        grasp: the grasp planned on the nominal model.
        hand: the description of the hand in the plant.
        tol: the largest distance left between a sphere centre and its target [m].
        max_iter: Newton steps per finger at most.

    Raises:
        GraspError: a finger of the simulated hand does not reach its contact.
    """
    p_TipS = [centre for _, centre, _ in tip_spheres(plant, scene_graph, hand)]
    context = plant.CreateDefaultContext()
    q = grasp.q.copy()
    plant.SetPositions(context, q)
    world = plant.world_frame()
    for i, (finger, chain) in enumerate(zip(hand.finger_names, finger_chains(plant, hand))):
        tip = chain[-1].child_body()
        cols = [j.position_start() for j in chain]
        target = grasp.X_WO.multiply(grasp.p_OS[i])
        for _ in range(max_iter):
            plant.SetPositions(context, q)
            err = target - plant.CalcPointsPositions(context, tip.body_frame(), p_TipS[i], world)[:, 0]
            if np.linalg.norm(err) < tol:
                break
            J = plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kQDot, tip.body_frame(), p_TipS[i], world, world
            )[:, cols]
            q[cols] += np.clip(np.linalg.lstsq(J, err, rcond=None)[0], -0.3, 0.3)
        else:
            raise GraspError(f"the simulated {finger} cannot reach its planned contact (residual {np.linalg.norm(err) * 1e3:.2f} mm)")
    return q
