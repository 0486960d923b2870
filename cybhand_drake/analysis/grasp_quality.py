"""Grasp analysis at any configuration: finger Jacobians, singularity, friction cones, force closure.

Nomenclature of the paper: σ_i1 ≥ σ_i2 ≥ σ_i3 are the singular values of finger i's
Jacobian κ_i (3×3, contact point C_i, in W) [m/rad]; κ_h = blockdiag(κ_1 … κ_F).
Because κ_h is block diagonal, its singular values are the union of the fingers',
so its condition number is max σ / min σ over all fingers, and its smallest singular
value is the spectral-norm distance from κ_h to the nearest singular matrix
(Eckart–Young): the distance to a singular configuration used here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import Context
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from cybhand_drake.grasp import solve_fingers
from cybhand_drake.grasp_math import cross, friction_ratio, grasp_map, internal_force, null_space_projector, right_pseudoinverse
from cybhand_drake.hand import HandModel

__all__ = [
    "GraspQuality",
    "analyse_grasp",
    "holding_forces",
    "friction_margins",
    "force_closure",
    "TrajectorySingularity",
    "trajectory_singularity",
]


@dataclass
class GraspQuality:
    """Quality figures of one grasp configuration.

    For a hand of F fingers of three joints:

    Attributes:
        sigma: (F, 3) σ_i1 ≥ σ_i2 ≥ σ_i3 of each finger Jacobian [m/rad].
        manipulability: (F,) w_i = σ_i1 σ_i2 σ_i3 (= |det κ_i| for a finger of three joints) [m³/rad³].
        hand_manipulability: |det κ_h| = Π w_i [m^3F/rad^3F].
        condition_number: κ(κ_h) = max σ / min σ over all fingers.
        distance_to_singularity: min σ over all fingers [m/rad].
        forces: (F, 3) fingertip forces on the object, in W, the margins were computed for [N].
        friction_ratio: (F,) tangential / (μ · pressing) force, ≤ 1 inside the cone.
        friction_margin_deg: (F,) half-angle of the cone, atan μ, minus the force's angle
            from the inward normal [deg]; negative outside the cone.
        force_closure: whether the frictional contacts can resist every wrench.
        closure_margin: the force-closure LP's margin (> 0 for closure), see :func:`force_closure`.
        epsilon: Ferrari–Canny quality of the linearised cones (0 without closure) [N].
    """

    sigma: np.ndarray
    manipulability: np.ndarray
    hand_manipulability: float
    condition_number: float
    distance_to_singularity: float
    forces: np.ndarray
    friction_ratio: np.ndarray
    friction_margin_deg: np.ndarray
    force_closure: bool
    closure_margin: float
    epsilon: float

    def as_dict(self) -> dict:
        """Plain lists and floats, for JSON."""
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


def holding_forces(hand: HandModel, contacts, squeeze_force: float) -> np.ndarray:
    """Fingertip forces of Eq. 11 holding the object at rest: φ = G⁺ F_b + φ_cd.

    With the object still, F_b = (−m g, 0) and φ_cd the commanded squeeze projected on
    the null space of G.

    Returns:
        (F, 3) forces on the object, in W [N].
    """
    G = grasp_map(contacts.r)
    G_pinv = right_pseudoinverse(G)
    wrench = np.r_[-hand.object_mass * hand.gravity, np.zeros(3)]
    phi = G_pinv @ wrench + internal_force(contacts.n_W, squeeze_force, null_space_projector(G, G_pinv))
    return phi.reshape(-1, 3)


def friction_margins(forces: np.ndarray, normals: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """(ratio (F,), angular margin (F,) [deg]) of contact forces against their friction cones.

    Args:
        forces: (F, 3) forces on the object [N].
        normals: (F, 3) outward object normals.
        mu: Coulomb friction coefficient.
    """
    ratios = np.array([friction_ratio(f, n, mu) for f, n in zip(forces, normals)])
    angles = np.array([np.arccos(np.clip(-(f @ n) / max(np.linalg.norm(f), 1e-300), -1, 1)) for f, n in zip(forces, normals)])
    return ratios, np.degrees(np.arctan(mu) - angles)


def _cone_wrenches(r, normals, mu: float, edges: int, length: float) -> np.ndarray:
    """(6, F·edges) wrenches of unit forces along the edges of the linearised friction cones.

    Torques are divided by ``length`` so that force and torque share units [N].
    """
    columns = []
    for r_i, n_i in zip(r, normals):
        inward = -n_i
        t1 = np.cross(inward, [1.0, 0.0, 0.0] if abs(inward[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(inward, t1)
        for a in np.linspace(0, 2 * np.pi, edges, endpoint=False):
            f = inward + mu * (np.cos(a) * t1 + np.sin(a) * t2)
            f /= np.linalg.norm(f)
            columns.append(np.r_[f, cross(r_i, f) / length])
    return np.array(columns).T


def force_closure(
    r: np.ndarray, normals: np.ndarray, mu: float, *, edges: int = 8, length: float | None = None
) -> tuple[bool, float, float]:
    """Force-closure test of frictional point contacts with linearised cones.

    The grasp is force closure when the cone-edge wrenches W positively span R⁶: W has
    rank 6 and some strictly positive combination of them sums to zero. The LP
    max s subject to W λ = 0, Σλ = 1, λ ≥ s decides it (closure iff s > 0). The
    Ferrari–Canny ε is the radius of the largest ball about the origin inside the
    convex hull of the edge wrenches (torques scaled by 1/length).

    Args:
        r: (F, 3) contact points relative to O, in W [m].
        normals: (F, 3) outward normals.
        mu: Coulomb friction coefficient.
        edges: edges per linearised cone.
        length: torque scale [m]; default the largest |r_i|.

    Returns:
        Whether the grasp is force closure, the LP's margin s, and the Ferrari–Canny ε [N].
    """
    r, normals = np.asarray(r, float), np.asarray(normals, float)
    length = float(np.max(np.linalg.norm(r, axis=1))) if length is None else length
    W = _cone_wrenches(r, normals, mu, edges, length)
    k = W.shape[1]
    if np.linalg.matrix_rank(W) < 6:
        return False, 0.0, 0.0
    # Variables (λ_1 … λ_k, s); maximise s.
    cost = np.r_[np.zeros(k), -1.0]
    A_eq = np.vstack([np.c_[W, np.zeros(6)], np.r_[np.ones(k), 0.0]])
    b_eq = np.r_[np.zeros(6), 1.0]
    A_ub = np.c_[-np.eye(k), np.ones(k)]  # s − λ_j ≤ 0
    result = linprog(cost, A_ub=A_ub, b_ub=np.zeros(k), A_eq=A_eq, b_eq=b_eq, bounds=[(0, None)] * k + [(None, 1.0)])
    margin = float(-result.fun) if result.status == 0 else 0.0
    closure = margin > 1e-9
    epsilon = 0.0
    if closure:
        try:
            hull = ConvexHull(W.T)
            epsilon = float(np.min(-hull.equations[:, -1]))
        except QhullError:
            epsilon = 0.0
    return closure, margin, epsilon


def analyse_grasp(
    hand: HandModel, context: Context, x: np.ndarray, *, squeeze_force: float, forces: np.ndarray | None = None,
    edges: int = 8,
) -> GraspQuality:  # fmt: skip
    """Every grasp figure at plant state x.

    Args:
        hand: a float HandModel.
        context: a context of its plant (overwritten with x).
        x: (nq + nv,) plant state.
        squeeze_force: commanded squeeze per finger [N], for the default forces.
        forces: (F, 3) or (3F,) fingertip forces on the object in W [N] (measured, for
            example); default :func:`holding_forces`.
        edges: edges per linearised friction cone.
    """
    hand.plant.SetPositionsAndVelocities(context, np.asarray(x, float))
    contacts = hand.contacts(context, x)
    sigma = np.linalg.svd(hand.finger_jacobians(context, contacts.p_TipC), compute_uv=False)
    w = np.prod(sigma, axis=1)
    forces = holding_forces(hand, contacts, squeeze_force) if forces is None else np.asarray(forces, float).reshape(-1, 3)
    mu = hand.geometry.mu
    ratios, angle_margin = friction_margins(forces, contacts.n_W, mu)
    closure, margin, epsilon = force_closure(contacts.r, contacts.n_W, mu, edges=edges)
    return GraspQuality(
        sigma=sigma,
        manipulability=w,
        hand_manipulability=float(np.prod(w)),
        condition_number=float(sigma.max() / sigma.min()),
        distance_to_singularity=float(sigma.min()),
        forces=forces,
        friction_ratio=ratios,
        friction_margin_deg=angle_margin,
        force_closure=closure,
        closure_margin=margin,
        epsilon=epsilon,
    )


@dataclass
class TrajectorySingularity:
    """Finger singular values along a desired object trajectory.

    Attributes:
        times: (n,) [s]; sigma: (n, F, 3) σ_i1..σ_i3 at each time [m/rad].
        distance: (n,) min σ over the fingers, the distance to singularity [m/rad].
        condition_number: (n,) κ(κ_h).
        closest_time: when the distance is smallest [s]; closest_finger: which finger (0–3).
    """

    times: np.ndarray
    sigma: np.ndarray
    distance: np.ndarray
    condition_number: np.ndarray
    closest_time: float
    closest_finger: int


def trajectory_singularity(loop, duration: float, samples: int = 100) -> TrajectorySingularity:
    """Follow the loop's desired trajectory with the contacts fixed on the object and track σ.

    The fingers' inverse kinematics is solved at every sample (as
    :func:`cybhand_drake.simulation.check_trajectory` does) and the singular values
    are taken at the contact points.

    Raises:
        GraspError: a finger cannot follow the trajectory.
    """
    hand = loop.hand
    context = hand.plant.CreateDefaultContext()
    hand.plant.SetPositions(context, loop.grasp.q)
    times = np.linspace(0.0, duration, samples)
    q = loop.grasp.q_hand
    sigmas = []
    for t in times:
        pose = np.asarray(loop.reference(t)[0], float)
        X_WO = RigidTransform(RollPitchYaw(pose[3:]), pose[:3])
        q = solve_fingers(hand, context, X_WO, loop.grasp.p_OS, q, loop.config.grasp.singular_sigma)
        x = np.r_[hand.plant.GetPositions(context), np.zeros(hand.nv)]
        contacts = hand.contacts(context, x)
        sigmas.append(np.linalg.svd(hand.finger_jacobians(context, contacts.p_TipC), compute_uv=False))
    sigma = np.array(sigmas)
    distance = sigma.min(axis=(1, 2))
    k = int(np.argmin(distance))
    return TrajectorySingularity(
        times=times,
        sigma=sigma,
        distance=distance,
        condition_number=sigma.max(axis=(1, 2)) / distance,
        closest_time=float(times[k]),
        closest_finger=int(np.argmin(sigma[k, :, -1])),
    )
