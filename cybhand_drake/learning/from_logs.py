"""The network from the hand: the mapper's training patterns made from a collect folder's sensor logs.

The paper's network learns "the nonlinear functional relating the entire hand joints
positions and displacements to object displacement". Here it learns it from what the
hand's sensors gave (:func:`cybhand_drake.calibration.collect`), never from the model.

Two things rule the data out as the paper's patterns directly. 10 ms of motion is a
tenth of a millimetre, under the camera's noise (0.5 mm, 0.01 rad), so increments must
be long (:data:`WINDOW_S`). Fitted as ΔΘ = N Δu, the noise in the input Δu would then
flatten N. And the joint angles are no function of the object's pose: the fingertips
roll, so a pose is reached with other joint angles each time.

So the map is learned forward, with the precise quantity as its input:

1. **The forward map, Δu = F(Θ) ΔΘ.** Over windows of :data:`WINDOW_S`, the camera's
   displacement Δu = (Δp [m], Δr [rad], Δr the rotation vector of R_b R_aᵀ) against the
   encoders' ΔΘ. F (6 × n, n the hand's joints) is the linear least-squares F₀ of all windows plus a torch
   MLP of Θ at the window's middle (:data:`FORWARD_HIDDEN`, its last layer starting at
   zero), fitted by least squares weighted by the camera's σ and stopped where a fifth
   of the fitted windows, held back, stop improving (at F₀ itself when they never do).
   The camera's noise is in the target, where it averages out; the encoders' noise on
   ΔΘ is small against a window's motion.
2. **Its inverse on the motions the grasp allows.** Only joint motions that keep the
   fingertips on the object occur: a 6-dimensional subspace of the n that turns with
   the posture, and that F alone does not see. At a posture, U (n × 6) spans the
   principal directions of the joint motions ΔΘ observed over :data:`SUBSPACE_WINDOW_S`
   everywhere in the fitted time, each weighted by a Gaussian of its distance in Θ
   (:data:`SUBSPACE_BANDWIDTH` of Θ's spread), and N = U (F U)⁻¹ is the inverse of F
   whose joint motions lie there (F N = I). Measured against the simulated hand's true
   subspace (60 s of `miscalibrated`): 2.4° at the largest principal angle, where the
   120 nearest 1.5 s windows gave 8° and a joint-space squeeze 5 % of the commanded motion.
3. **The mapper's patterns.** At each frame's encoder readings Θ_k, a random small
   displacement Δu (as the sampled configurations of
   :mod:`cybhand_drake.learning.patterns` draw it) and ΔΘ = N(Θ_k) Δu: the patterns
   :func:`~cybhand_drake.learning.training.run_training` takes, so the network is the
   one the paper describes, only taught by the hand.

No window or motion spans two episodes of a collect (the hand grasped again between
them). The last :data:`HELD_OUT_SHARE` of the exploration's time is held out of the fit; F's
residual there is reported beside the SDF's model's (the inverse of its κ_h⁻¹Gᵀ at the
same joint angles and camera pose) in :class:`ForwardMapFit`.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from pydrake.math import RollPitchYaw, RotationMatrix

from cybhand_drake.config import PatternConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.learning.patterns import ARRAYS, PatternSet, rotation_vector
from cybhand_drake.models import model_digest
from cybhand_drake.systems.trajectory import random_direction

__all__ = ["ForwardMapFit", "fit_forward_map", "patterns_from_logs", "HELD_OUT_SHARE", "WINDOW_S", "FORWARD_HIDDEN", "MINIMUM_S"]

#: Share of the exploration's time (its end) held out of the fit.
HELD_OUT_SHARE = 0.2
#: Length of the windows the displacements are taken over [s], and the stride between their starts [s].
WINDOW_S, STRIDE_S = 1.5, 0.05
#: Hidden widths of the forward map's MLP (tanh), and the full-batch Adam steps and rate that fit it.
FORWARD_HIDDEN = (32, 32)
FORWARD_STEPS, FORWARD_RATE, CHECK_EVERY = 1500, 3e-3, 25
#: Joint-motion directions the data excite less than this share of the most excited are left out of F₀.
RCOND = 0.05
#: The largest condition number of F U (rows in units of the camera's noise) an inverse is taken of.
MAX_CONDITION = 1e4
#: The shortest exploration a network is made from [s] (its last fifth held out).
MINIMUM_S = 15.0
#: The joint motions whose principal directions span the grasp's subspace: over this time [s], one starting at every frame.
SUBSPACE_WINDOW_S = 0.5
#: Their weights' Gaussian bandwidth in Θ, in units of Θ's standard deviation per joint [-].
SUBSPACE_BANDWIDTH = 2.0
#: Displacements drawn per camera frame for the mapper's patterns.
DISPLACEMENTS_PER_FRAME = 2


@dataclass
class ForwardMapFit:
    """The fitted forward map Δu = F(Θ) ΔΘ, its inverse, and how well it predicts held-out windows.

    Attributes:
        model: the torch module: normalised Θ → F − F₀ (6 × n, rows divided by ``sigma``).
        linear: F₀ (6, n), rows divided by ``sigma``.
        theta_mean, theta_scale: Θ's normalisation [rad]; sigma: (6,) the camera's σ per
            row of Δu [m, rad] (the rows' weights); middles, motions: Θ at the middles of
            the fitted time's :data:`SUBSPACE_WINDOW_S` motions and their ΔΘ (M, n) [rad],
            which span the grasp's subspace.
        held_out_residual: RMS of the camera's Δu less F ΔΘ on the held-out windows,
            (position [m], rotation [rad]); model_held_out_residual: the same for the SDF's model.
        windows: (fitted, held out).
        mlp_steps: the MLP's Adam steps kept; 0 when no step improved the held-back
            windows, so that F is the constant F₀ (the logs fix no change of F with the posture).
    """

    model: torch.nn.Module
    linear: np.ndarray
    theta_mean: np.ndarray
    theta_scale: np.ndarray
    sigma: np.ndarray
    middles: np.ndarray
    motions: np.ndarray
    held_out_residual: tuple = (0.0, 0.0)
    model_held_out_residual: tuple = (0.0, 0.0)
    windows: tuple = (0, 0)
    mlp_steps: int = 0

    def forward(self, theta: np.ndarray) -> np.ndarray:
        """F (N, 6, n) at joint angles Θ (N, n) [m/rad, rad/rad]."""
        with torch.no_grad():
            z = torch.as_tensor((theta - self.theta_mean) / self.theta_scale, dtype=torch.float64)
            return (self.model(z).reshape(-1, 6, theta.shape[1]).numpy() + self.linear) * self.sigma[:, None]

    def subspace(self, theta: np.ndarray) -> np.ndarray:
        """U (N, n, 6): the principal directions of the observed joint motions, weighted by their nearness to each Θ (N, n)."""
        scaled = self.middles / self.theta_scale
        outer = np.einsum("mi,mj->mij", self.motions, self.motions).reshape(len(scaled), -1)
        out = np.empty((len(theta), theta.shape[1], 6))
        for n, th in enumerate(theta / self.theta_scale):
            weight = np.exp(-0.5 * np.sum((scaled - th) ** 2, axis=1) / SUBSPACE_BANDWIDTH**2)
            moments = (weight @ outer).reshape(theta.shape[1], theta.shape[1])
            out[n] = np.linalg.eigh(moments)[1][:, :-7:-1]  # the six largest
        return out

    def inverse(self, theta: np.ndarray) -> np.ndarray:
        """N (N, n, 6) at Θ (N, n): F's inverse whose joint motions are the grasp's, U (F U)⁻¹.

        Raises:
            ConfigError: at some Θ, F U does not have six directions the data separate
                from the camera's noise (condition number above :data:`MAX_CONDITION`).
        """
        U = self.subspace(theta)
        FU = self.forward(theta) @ U
        sigma = np.linalg.svd(FU / self.sigma[:, None], compute_uv=False)  # rows in units of the camera's noise
        if np.any(sigma[:, -1] * MAX_CONDITION < sigma[:, 0]):
            raise ConfigError("the logs do not move the object in six directions the fit can tell from the camera's "
                              "noise; collect a longer exploration")  # fmt: skip
        return U @ np.linalg.inv(FU)


def _windows(t: np.ndarray, theta: np.ndarray, R_WO: np.ndarray, p_WO: np.ndarray, episode: np.ndarray):
    """(Θ at the middle (M, n), ΔΘ (M, n), Δu (M, 6), the frames they start at (M,)) of overlapping windows, each in one episode."""
    period = np.median(np.diff(t))
    n, stride = max(2, int(round(WINDOW_S / period))), max(1, int(round(STRIDE_S / period)))
    a = np.arange(0, len(t) - n, stride)
    a = a[episode[a] == episode[a + n]]
    b = a + n
    du = np.array([np.r_[p_WO[j] - p_WO[i], rotation_vector(R_WO[j] @ R_WO[i].T)] for i, j in zip(a, b)])
    return (theta[a] + theta[b]) / 2, theta[b] - theta[a], du, a


def _mlp(widths) -> torch.nn.Module:
    layers = []
    for a, b in zip(widths[:-1], widths[1:]):
        layers += [torch.nn.Linear(a, b, dtype=torch.float64), torch.nn.Tanh()]
    return torch.nn.Sequential(*layers[:-1])


def held_out_start(t: np.ndarray) -> float:
    """The time [s] from which frames (of times t [s]) are held out: the last HELD_OUT_SHARE of them."""
    return t[0] + (t[-1] - t[0]) * (1 - HELD_OUT_SHARE)


def fit_forward_map(
    t: np.ndarray, theta: np.ndarray, R_WO: np.ndarray, p_WO: np.ndarray, sigma: np.ndarray, seed: int = 0,
    baseline: Callable[[np.ndarray, int], np.ndarray] | None = None, episode: np.ndarray | None = None,
) -> ForwardMapFit:  # fmt: skip
    """Fit F on the windows starting in the first 1 − HELD_OUT_SHARE of the time, and measure it on the rest.

    Args:
        t: (K,) the frames' times [s].
        theta: (K, n) encoder readings at them [rad].
        R_WO: (K, 3, 3) the camera's orientations.
        p_WO: (K, 3) the camera's positions [m].
        sigma: (6,) the camera's σ per row of Δu (√2 × a frame's: a window's ends are
            two frames) [m, rad].
        seed: the seed of the fit's random draws.
        baseline: optional callable (Θ (n,), index of the window's start frame) ↦ the SDF's
            model's F (6, n), for its held-out residual.
        episode: (K,) the collect episode of each frame (no motion is taken across two);
            default: one episode.
    """
    episode = np.zeros(len(t), int) if episode is None else np.asarray(episode)
    middle, dtheta, du, first = _windows(t, theta, R_WO, p_WO, episode)
    cut = held_out_start(t)
    train, held = t[first] + WINDOW_S <= cut, t[first] >= cut
    mean, scale = middle[train].mean(0), middle[train].std(0) + 1e-9
    sigma = np.asarray(sigma, float)
    linear = np.linalg.lstsq(dtheta[train], du[train] / sigma, rcond=RCOND)[0].T
    span = max(1, int(round(SUBSPACE_WINDOW_S / np.median(np.diff(t)))))
    fitted = (t[span:] <= cut) & (episode[span:] == episode[:-span])
    fit = ForwardMapFit(None, linear, mean, scale, sigma, ((theta[span:] + theta[:-span]) / 2)[fitted],
                        (theta[span:] - theta[:-span])[fitted], windows=(int(train.sum()), int(held.sum())))  # fmt: skip
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(seed)
        n = dtheta.shape[1]
        model = _mlp((n, *FORWARD_HIDDEN, 6 * n))
        with torch.no_grad():  # start at F₀
            model[-1].weight.zero_()
            model[-1].bias.zero_()
        F0 = torch.as_tensor(linear)
        rows = np.flatnonzero(train)
        check = np.zeros(len(rows), bool)
        check[np.random.default_rng([seed, 13]).permutation(len(rows))[: len(rows) // 5]] = True

        def loss(part):
            z = torch.as_tensor((middle[part] - mean) / scale)
            predicted = torch.einsum("nij,nj->ni", model(z).reshape(-1, 6, n) + F0, torch.as_tensor(dtheta[part]))
            return torch.mean((predicted - torch.as_tensor(du[part] / sigma)) ** 2)

        optimiser = torch.optim.Adam(model.parameters(), lr=FORWARD_RATE)
        with torch.no_grad():
            best = (float(loss(rows[check])), copy.deepcopy(model.state_dict()), 0)
        for step in range(1, FORWARD_STEPS + 1):
            optimiser.zero_grad()
            loss(rows[~check]).backward()
            optimiser.step()
            if step % CHECK_EVERY == 0:
                with torch.no_grad():
                    held_back = float(loss(rows[check]))
                if held_back < best[0]:
                    best = (held_back, copy.deepcopy(model.state_dict()), step)
        model.load_state_dict(best[1])
        fit.mlp_steps = best[2]
    finally:
        torch.set_num_threads(threads)
    fit.model = model.eval()

    def residual(F):
        r = du[held] - np.einsum("nij,nj->ni", F, dtheta[held])
        return float(np.sqrt(np.mean(r[:, :3] ** 2))), float(np.sqrt(np.mean(r[:, 3:] ** 2)))

    fit.held_out_residual = residual(fit.forward(middle[held]))
    if baseline is not None:
        fit.model_held_out_residual = residual(np.array([baseline(middle[k], first[k]) for k in np.flatnonzero(held)]))
    return fit


def patterns_from_logs(folder, seed: int = 0, seconds: float | None = None) -> tuple[PatternSet, PatternSet, ForwardMapFit]:
    """Training and held-out patterns of the mapper from a collect folder (module docstring).

    Args:
        seconds: use only the first ``seconds`` of the logs (a learning curve); default: all.

    Returns:
        (training patterns at the fitted frames, held-out patterns at the held-out
        frames, the forward map's fit). Their metadata name the logs.

    Raises:
        ConfigError: the folder's data are missing or malformed, or too few frames.
    """
    from cybhand_drake.calibration import camera_frames, read_sensors
    from cybhand_drake.learning.patterns import _Kinematics
    from cybhand_drake.simulation import environment

    start = time.perf_counter()
    table, config, record = read_sensors(folder)
    if seconds is not None:
        table = table[table["t [s]"] <= seconds]
    config = dataclasses.replace(config, calibration=None)
    kin = _Kinematics(config)
    t, theta, R_WO, p_WO = camera_frames(table, kin.hand.joint_names)
    episode = None  # (folders collected before episodes have no column: one episode)
    if "episode" in table:
        episode = table["episode"].to_numpy()[np.searchsorted(table["t [s]"].to_numpy(float), t, side="right") - 1]
    if t[-1] - t[0] < MINIMUM_S - 0.1:  # the last frames of a collect of MINIMUM_S seconds end a frame or two short
        raise ConfigError(f"{Path(folder)} holds {t[-1] - t[0]:.1f} s of camera frames; a network needs at least "
                          f"{MINIMUM_S:g} s of exploration")  # fmt: skip
    sensing = config.sensing
    sigma = np.sqrt(2) * np.r_[np.full(3, sensing.camera_position_noise), np.full(3, sensing.camera_orientation_noise)]
    sigma = np.where(sigma > 0, sigma, 1e-4)

    poses = np.array([np.r_[p, RollPitchYaw(RotationMatrix(R)).vector()] for R, p in zip(R_WO, p_WO)])

    def baseline(theta_mid, k):  # the SDF's model: the inverse of its κ_h⁻¹Gᵀ at the window's start pose
        return np.linalg.pinv(kin.joint_map(theta_mid, poses[k]))

    fit = fit_forward_map(t, theta, R_WO, p_WO, sigma, seed, baseline=baseline, episode=episode)
    patterns = PatternConfig(trajectories=0, configurations=len(theta) * DISPLACEMENTS_PER_FRAME)
    scale = patterns.range_scale
    rng = np.random.default_rng([seed, 11])
    N = fit.inverse(theta)
    rows = {k: [] for k in ARRAYS}
    for k in range(len(theta)):
        for _ in range(DISPLACEMENTS_PER_FRAME):
            du = rng.uniform() * 2 * np.pi * patterns.time_step / patterns.period_range[0] * random_direction(rng, scale, False)
            rows["theta"].append(theta[k])
            rows["u"].append(poses[k])
            rows["du"].append(du)
            rows["dtheta"].append(N[k] @ du)
            rows["dtheta_prev"].append(N[k] @ du)
            rows["group"].append(k)
    arrays = {k: np.array(v) for k, v in rows.items()}
    held_out = t[arrays["group"]] >= held_out_start(t)
    metadata = {
        "patterns": patterns.to_dict(), "scenario": config.to_dict(), "seed": seed,
        "model_digest": model_digest(config.grasp.object, config.grasp.hand), "rest_pose": kin.rest.tolist(),
        "logs": str(Path(folder).resolve()), "exploration_seed": record.get("exploration_seed"),
        "forward_map": {"held_out_residual_m_rad": list(fit.held_out_residual),
                        "model_held_out_residual_m_rad": list(fit.model_held_out_residual),
                        "camera_sigma_m_rad": [float(sigma[0]), float(sigma[3])], "windows": list(fit.windows),
                        "window_s": WINDOW_S, "hidden": list(FORWARD_HIDDEN), "mlp_steps": fit.mlp_steps,
                        "seconds": time.perf_counter() - start},
        "environment": environment(),
    }  # fmt: skip
    train_set = PatternSet({k: v[~held_out] for k, v in arrays.items()}, metadata)
    test_set = PatternSet({k: v[held_out] for k, v in arrays.items()}, metadata)
    return train_set, test_set, fit
