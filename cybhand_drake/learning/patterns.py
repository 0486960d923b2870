"""Training patterns for the neural mapper, made as the paper makes them (section 6.1).

Two sources, both about the grasp at rest of a scenario:

- **Trajectories.** The object follows a trajectory (a sinusoid on a random axis, or
  a smooth displacement to a random pose and back) and the conventional inverse
  Jacobian drives the hand along it: Θ_{k+1} = Θ_k + κ_h⁻¹Gᵀ(Θ, u) Δu_k, integrated
  with the midpoint rule, the fingertips rolling on the object as the rigid
  contact constraint dictates. Every step k gives one pattern.
- **Configurations.** A random object pose in the range, the finger inverse
  kinematics with the contacts fixed on the object, and a random small motion Δu
  mapped through κ_h⁻¹Gᵀ (ΔΘ_{k−1} is taken equal to ΔΘ_k: a constant-twist step).

Quantities (all in the world frame W):

- u = (p_WO [m], roll, pitch, yaw [rad]) the object pose;
- Δu = (Δp [m], Δr [rad]) its displacement over one step, Δr the rotation vector of
  R_{k+1} R_kᵀ, so that Δu ≈ u̇ Δt with u̇ = (v_WO, ω_WO) the object twist;
- Θ (n,) the hand joint angles [rad]; ΔΘ_k = Θ_{k+1} − Θ_k.

A pose offset δu from rest is in the range when ‖(δp / max_translation,
δr / max_rotation)‖ ≤ 1 (:class:`cybhand_drake.config.PatternConfig`).
"""

from __future__ import annotations

import multiprocessing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from cybhand_drake.config import PatternConfig, ScenarioConfig
from cybhand_drake.diagram import make_hand
from cybhand_drake.errors import ConfigError, GraspError
from cybhand_drake.grasp import full_positions, min_singular_values, solve_fingers
from cybhand_drake.models import model_digest
from cybhand_drake.npz import read_npz, write_npz
from cybhand_drake.progress import progress_bar
from cybhand_drake.systems.mapper import analytic_joint_motion
from cybhand_drake.systems.trajectory import random_direction, draw_segment, segment_offset

__all__ = ["PatternSet", "generate_patterns", "load_patterns", "rotation_vector", "ARRAYS"]

#: The arrays of a pattern set: name → (columns, meaning); "n" is the hand's joints.
ARRAYS = {
    "theta": ("n", "hand joint angles Θ_k [rad]"),
    "u": (6, "object pose u_k = (p_WO [m], roll, pitch, yaw [rad])"),
    "du": (6, "object displacement Δu_k = (Δp [m], Δr [rad]) in W"),
    "dtheta_prev": ("n", "previous joint displacement ΔΘ_{k−1} [rad]"),
    "dtheta": ("n", "joint displacement ΔΘ_k [rad], the target"),
    "group": (0, "trajectory index (≥ 0), or −1 for a sampled configuration"),
}
FORMAT = "cybhand-patterns/1"


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (axis · angle [rad]) of a rotation matrix, angle < π."""
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    s, c = np.linalg.norm(w), (np.trace(R) - 1) / 2
    angle = np.arctan2(s, c)
    return w * (angle / s if s > 1e-12 else 1.0)


def _pose(u) -> RigidTransform:
    return RigidTransform(RollPitchYaw(u[3:]), u[:3])


def _displacement(u0, u1) -> np.ndarray:
    """Δu from pose u0 to pose u1 (see the module docstring)."""
    R0 = RollPitchYaw(u0[3:]).ToRotationMatrix().matrix()
    R1 = RollPitchYaw(u1[3:]).ToRotationMatrix().matrix()
    return np.r_[u1[:3] - u0[:3], rotation_vector(R1 @ R0.T)]


@dataclass
class PatternSet:
    """Patterns, one row each (see :data:`ARRAYS`), and how they were made.

    Attributes:
        arrays: name → array of shape (P, columns) (``group``: (P,)).
        metadata: the pattern and scenario configuration, seed, model digests,
            package versions, the trajectories' parameters and rejection counts.
    """

    arrays: dict[str, np.ndarray]
    metadata: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.arrays["dtheta"])

    def subset(self, rows) -> "PatternSet":
        """The patterns at ``rows`` (an index or mask array), same metadata."""
        return PatternSet({k: v[rows] for k, v in self.arrays.items()}, self.metadata)

    def save(self, path: str | Path) -> Path:
        """Write a compressed ``.npz`` (the arrays as float32, metadata as JSON)."""
        stored = {k: (v.astype(np.int32) if k == "group" else v.astype(np.float32)) for k, v in self.arrays.items()}
        return write_npz(path, {"format": FORMAT, **self.metadata}, stored)


def load_patterns(path: str | Path) -> PatternSet:
    """Read a pattern set written by :meth:`PatternSet.save`.

    Raises:
        ConfigError: the file is missing, not a pattern set, incomplete, empty, of
            inconsistent shapes, or holds non-finite values or fractional groups.
    """
    metadata, stored = read_npz(path, "pattern file", FORMAT)
    missing = sorted(set(ARRAYS) - set(stored))
    if missing:
        raise ConfigError(f"{path}: missing arrays {missing}")
    stored = {k: stored[k] for k in ARRAYS}
    rows = {len(v) for v in stored.values()}
    n = stored["theta"].shape[1] if stored["theta"].ndim == 2 else -1
    columns = [n if c == "n" else c for c, _ in ARRAYS.values()]
    if len(rows) != 1 or n < 6 or any(v.shape[1:] != ((c,) if c else ()) for v, c in zip(stored.values(), columns)):
        raise ConfigError(f"{path}: arrays of inconsistent shapes")
    if rows == {0}:
        raise ConfigError(f"{path} holds no patterns")
    if not all(np.all(np.isfinite(v)) for v in stored.values()):
        raise ConfigError(f"{path} holds non-finite values")
    group = stored["group"].astype(np.float64)  # compared in float64, whatever the stored dtype
    if np.any(group != np.round(group)) or np.any(np.abs(group) > np.iinfo(np.int32).max):
        raise ConfigError(f"{path}: group must hold whole numbers (trajectory indices or -1)")
    arrays = {k: v.astype(np.int64 if k == "group" else np.float64) for k, v in stored.items()}
    return PatternSet(arrays, metadata)


class _Kinematics:
    """κ_h⁻¹Gᵀ of the scenario's hand at (Θ, u), on one model-plant context."""

    def __init__(self, config: ScenarioConfig):
        self.hand, self.grasp = make_hand(config)
        self.singular_sigma = config.grasp.singular_sigma
        self.context = self.hand.plant.CreateDefaultContext()
        self.rest = np.r_[self.grasp.X_WO.translation(), RollPitchYaw(self.grasp.X_WO.rotation()).vector()]
        self._x = np.zeros(self.hand.nq + self.hand.nv)

    def set(self, theta, u) -> None:
        self._x[: self.hand.nq] = full_positions(self.hand, theta, _pose(u))
        self.hand.plant.SetPositionsAndVelocities(self.context, self._x)

    def joint_map(self, theta, u) -> np.ndarray:
        """N (n, 6) at joint angles Θ and object pose u."""
        self.set(theta, u)
        return analytic_joint_motion(self.hand, self.context, self._x)[0]

    def admissible(self, theta, u) -> bool:
        """Θ within the joint limits and no finger singular (σ_min ≥ grasp.singular_sigma) at pose u."""
        hand = self.hand
        if np.any(theta < hand.joint_lower) or np.any(theta > hand.joint_upper):
            return False
        self.set(theta, u)
        return bool(min_singular_values(hand, self.context).min() >= self.singular_sigma)


def _rollout(kin: _Kinematics, offset, period: float, dt: float):
    """Drive the hand along rest + offset(t) by the inverse Jacobian; rows or None if it fails."""
    steps = int(round(period / dt))
    u = np.array([kin.rest + offset(k * dt / 2) for k in range(2 * steps + 1)])  # poses at half steps
    theta = [kin.grasp.q_hand.copy()]
    du = []
    for k in range(steps):
        step = _displacement(u[2 * k], u[2 * k + 2])
        half = theta[-1] + kin.joint_map(theta[-1], u[2 * k]) @ _displacement(u[2 * k], u[2 * k + 1])
        theta.append(theta[-1] + kin.joint_map(half, u[2 * k + 1]) @ step)
        du.append(step)
        if not kin.admissible(theta[-1], u[2 * k + 2]):
            return None
    theta, du = np.array(theta), np.array(du)
    dtheta = np.diff(theta, axis=0)
    # Pattern k needs ΔΘ_{k−1}: start at k = 1.
    return {"theta": theta[1:-1], "u": u[2:-2:2], "du": du[1:], "dtheta_prev": dtheta[:-1], "dtheta": dtheta[1:]}


def _configuration(kin: _Kinematics, rng, config: PatternConfig, scale):
    """One sampled grasp configuration and a random small motion; None if unreachable."""
    u = kin.rest + rng.uniform() ** (1 / 6) * random_direction(rng, scale, single_axis=False)
    try:
        theta = solve_fingers(kin.hand, kin.context, _pose(u), kin.grasp.p_OS, kin.grasp.q_hand, kin.singular_sigma)
    except GraspError:
        return None
    # Steps as large as the fastest trajectory's: 2π (range) / (shortest period) · Δt.
    du = rng.uniform() * 2 * np.pi * config.time_step / config.period_range[0] * random_direction(rng, scale, False)
    dtheta = kin.joint_map(theta, u) @ du
    return {"theta": theta, "u": u, "du": du, "dtheta_prev": dtheta, "dtheta": dtheta}


_WORKER: dict = {}


def _init_worker(scenario_dict: dict) -> None:
    _WORKER["kin"] = _Kinematics(ScenarioConfig.from_dict(scenario_dict))


def _make(task):
    """Patterns of one task ("trajectory" | "configuration", index, seed, config); picklable."""
    kind, index, seed, config = task
    kin = _WORKER["kin"]
    scale = config.range_scale
    # One generator per task, so the patterns do not depend on how tasks are shared out.
    rng = np.random.default_rng([seed, 0 if kind == "trajectory" else 1, index])
    if kind == "configuration":
        return kind, None, _configuration(kin, rng, config, scale)
    params = draw_segment(rng, scale, config.period_range, config.sinusoid_fraction)
    offset = lambda t: segment_offset(params["kind"], params["amplitude"], params["period"], t)[0]  # noqa: E731
    return kind, params, _rollout(kin, offset, params["period"], config.time_step)


def generate_patterns(
    config: PatternConfig,
    scenario: ScenarioConfig | None = None,
    seed: int = 0,
    progress: bool = True,
    workers: int = 1,
) -> PatternSet:
    """Make a pattern set (see the module docstring).

    Args:
        config: how many patterns of each source, their range and time step.
        scenario: the hand, object and grasp; default: the default scenario.
        seed: seed of every random draw; the set depends on it alone, not on ``workers``.
        progress: show a progress bar on stderr.
        workers: processes to share the work (1: this process).

    Raises:
        ConfigError: no pattern could be made (every trajectory and configuration left
            the joint limits or went singular).
    """
    from cybhand_drake.simulation import environment

    scenario = scenario or ScenarioConfig()
    tasks = [("trajectory", i, seed, config) for i in range(config.trajectories)]
    tasks += [("configuration", j, seed, config) for j in range(config.configurations)]
    bar = progress_bar(total=len(tasks), desc="patterns", enabled=progress, unit="task")
    if workers > 1:
        pool = multiprocessing.get_context("spawn").Pool(workers, _init_worker, (scenario.to_dict(),))
        # Trajectories cost a few hundred configurations each: hand them out one by one.
        results = pool.imap(_make, tasks, chunksize=1)
    else:
        pool = None
        _init_worker(scenario.to_dict())
        results = map(_make, tasks)
    rows, sampled, trajectories = [], [], []
    rejected = {"trajectory": 0, "configuration": 0}
    try:
        for kind, params, result in results:
            bar.update()
            if result is None:
                rejected[kind] += 1
            elif kind == "configuration":
                sampled.append(result)
            else:
                result["group"] = np.full(len(result["dtheta"]), len(trajectories))
                trajectories.append(params)
                rows.append(result)
    finally:
        bar.close()
        if pool is not None:
            pool.close()
    if sampled:
        rows.append({k: np.array([s[k] for s in sampled]) for k in sampled[0]} | {"group": np.full(len(sampled), -1)})
    if not rows:
        raise ConfigError("no pattern could be made: every trajectory and configuration was unreachable")
    arrays = {k: np.concatenate([r[k] for r in rows]) for k in ARRAYS}
    kin = _WORKER["kin"] if workers <= 1 else _Kinematics(scenario)  # this scenario's, not a stale one
    metadata = {
        "patterns": config.to_dict(),
        "scenario": scenario.to_dict(),
        "seed": seed,
        "model_digest": model_digest(scenario.grasp.object, scenario.grasp.hand),
        "rest_pose": kin.rest.tolist(),
        "joint_counts": list(kin.hand.joint_counts),
        "trajectories": trajectories,
        "rejected": {"trajectories": rejected["trajectory"], "configurations": rejected["configuration"]},
        "environment": environment(),
    }
    return PatternSet(arrays, metadata)
