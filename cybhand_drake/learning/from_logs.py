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
   zero), fitted by least squares weighted by the camera's σ and stopped where the
   windows of the fitted time's last fifth, held back, stop improving (at F₀ itself
   when they never do).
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

**With a prior** (:func:`patterns_from_logs`' ``prior``, the default of ``cybhand train
--from-logs``): the hand's network taught by its model, N_m(Θ). F is then N_m⁺ plus a
constant residual that the held-back windows must confirm, and U spans N_m's columns at
the readings shifted by δ, fitted so that the observed joint motions lie in it and kept
where the held-back motions confirm it (:func:`subspace_shift`). Logs that tell nothing the
model does not give the network's own patterns, and the network fine-tuned from it
(:func:`~cybhand_drake.learning.training.train`'s ``base``) stays itself: zero data give
the model, and data can only move it where the held-back windows and motions confirm.

No window or motion spans two episodes of a collect (the hand grasped again between
them). The last :data:`HELD_OUT_SHARE` of the exploration's time is held out of the fit; F's
residual there is reported beside the SDF's model's (the inverse of its κ_h⁻¹Gᵀ at the
same joint angles and camera pose) in :class:`ForwardMapFit`.
"""

from __future__ import annotations

import copy
import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from pydrake.math import RollPitchYaw, RotationMatrix
from scipy.spatial.transform import Rotation

from cybhand_drake.config import PatternConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.learning.patterns import ARRAYS, PatternSet, rotation_vector
from cybhand_drake.models import model_digest
from cybhand_drake.network import Network
from cybhand_drake.systems.trajectory import random_direction

__all__ = ["ForwardMapFit", "base_network", "fit_forward_map", "smoothing_half", "logs_patterns", "patterns_from_logs", "subspace_shift", "HELD_OUT_SHARE", "WINDOW_S", "FORWARD_HIDDEN", "MINIMUM_S"]

#: Share of the exploration's time (its end) held out of the fit.
HELD_OUT_SHARE = 0.2
#: Length of the windows the displacements are taken over [s].
WINDOW_S = 1.5
#: The stride between the windows' starts [s].
STRIDE_S = 0.05
#: The span a window's end is averaged over [s] (:func:`_windows`).
SMOOTHING_S = 0.1
#: Hidden widths of the forward map's MLP (tanh), and the full-batch Adam steps and rate that fit it.
FORWARD_HIDDEN = (32, 32)
FORWARD_STEPS, FORWARD_RATE, CHECK_EVERY = 1500, 3e-3, 25
#: Joint-motion directions the data excite less than this share of the most excited are left out of F₀.
RCOND = 0.05
#: The largest condition number of F U (rows in units of the camera's noise) an inverse is taken of.
MAX_CONDITION = 1e4
#: How many standard errors the held-back windows' loss must fall by for a step of the forward map's MLP to be kept.
SIGNIFICANCE = 2.0
#: The shortest exploration a network is made from [s] (its last fifth held out).
MINIMUM_S = 15.0
#: The joint motions whose principal directions span the grasp's subspace: over this time [s], one starting at every frame.
SUBSPACE_WINDOW_S = 0.5
#: Their weights' Gaussian bandwidth in Θ, in units of Θ's standard deviation per joint [-].
SUBSPACE_BANDWIDTH = 2.0
#: Displacements drawn per camera frame for the mapper's patterns.
DISPLACEMENTS_PER_FRAME = 2
#: The prior subspace's shift: Gauss-Newton steps, and the finite-difference step of their Jacobian [rad].
SHIFT_STEPS, SHIFT_DELTA = 4, 1e-4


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
            (position [m], rotation [rad]); model_held_out_residual: the same for the SDF's
            model; held_out_motion: the RMS of their Δu itself, likewise.
        windows: (fitted, held out).
        mlp_steps: the MLP's Adam steps kept; 0 when no step improved the held-back
            windows, so that F is the constant F₀ (the logs fix no change of F with the posture).
        subspace_shift: (n,) with a prior, the readings' shift δ [rad] at which the prior's
            columns span the grasp's subspace, U = span N_m(Θ + δ) (:func:`subspace_shift`);
            zero without a prior or where the held-back motions do not confirm it.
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
    held_out_motion: tuple = (0.0, 0.0)
    windows: tuple = (0, 0)
    mlp_steps: int = 0
    subspace_shift: np.ndarray | None = None

    def forward(self, theta: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        """F (N, 6, n) at joint angles Θ (N, n) [m/rad, rad/rad]; with a prior, the prior's F there (N, 6, n) plus the fitted residual."""
        with torch.no_grad():
            z = torch.as_tensor((theta - self.theta_mean) / self.theta_scale, dtype=torch.float64)
            fitted = (self.model(z).reshape(-1, 6, theta.shape[1]).numpy() + self.linear) * self.sigma[:, None]
        return fitted if prior is None else prior + fitted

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

    def inverse(self, theta: np.ndarray, prior: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """N (N, n, 6) at Θ (N, n): F's inverse whose joint motions are the grasp's, U (F U)⁻¹.

        Without a prior, U spans the observed joint motions (:meth:`subspace`). With one,
        ``prior`` maps Θ (N, n) to the prior model's own N_m (N, n, 6): U spans its columns
        at Θ + :attr:`subspace_shift` and F is N_m(Θ)⁺ plus the fitted residual, so that a
        residual and a shift of zero give N_m back.

        Raises:
            ConfigError: at some Θ, F U does not have six directions the data separate
                from the camera's noise (condition number above :data:`MAX_CONDITION`).
        """
        if prior is None:
            U = self.subspace(theta)
            FU = self.forward(theta) @ U
        else:
            U = np.linalg.qr(prior(theta + (0.0 if self.subspace_shift is None else self.subspace_shift)))[0]
            FU = self.forward(theta, np.linalg.pinv(prior(theta))) @ U
        sigma = np.linalg.svd(FU / self.sigma[:, None], compute_uv=False)  # rows in units of the camera's noise
        if np.any(sigma[:, -1] * MAX_CONDITION < sigma[:, 0]):
            raise ConfigError("the logs do not move the object in six directions the fit can tell from the camera's "
                              "noise; collect a longer exploration")  # fmt: skip
        return U @ np.linalg.inv(FU)


def smoothing_half(t: np.ndarray) -> int:
    """The frames on each side that a window's end is averaged over (:data:`SMOOTHING_S`), at the frames' times t [s]."""
    return int(round(SMOOTHING_S / np.median(np.diff(t)) / 2))


def _smoothed(values: np.ndarray, episode: np.ndarray, half: int) -> np.ndarray:
    """Each row the mean of the rows within ``half`` of it (K, …) in its own episode (fewer at an episode's ends)."""
    flat = values.reshape(len(values), -1)
    total = np.vstack([np.zeros(flat.shape[1]), np.cumsum(flat, axis=0)])
    k = np.arange(len(values))
    starts = np.r_[0, np.flatnonzero(np.diff(episode)) + 1]
    own = np.searchsorted(starts, k, side="right") - 1  # each row's episode, by its first row
    first, last = starts[own], np.r_[starts[1:], len(values)][own] - 1
    lo, hi = np.maximum(k - half, first), np.minimum(k + half, last)
    return ((total[hi + 1] - total[lo]) / (hi - lo + 1)[:, None]).reshape(values.shape)


def _windows(t: np.ndarray, theta: np.ndarray, R_WO: np.ndarray, p_WO: np.ndarray, episode: np.ndarray):
    """(Θ at the middle (M, n), ΔΘ (M, n), Δu (M, 6), the frames they start at (M,)) of overlapping windows, each in one episode.

    A window's ends are the frames' means over :data:`SMOOTHING_S` about them (readings,
    positions, and orientations as their mean quaternion): the camera's noise at an end
    falls by the square root of the frames averaged, and the motion, slow against the
    span, hardly changes (the error is the acceleration times the span squared).
    """
    period = np.median(np.diff(t))
    n, stride = max(2, int(round(WINDOW_S / period))), max(1, int(round(STRIDE_S / period)))
    half = smoothing_half(t)
    quaternions = Rotation.from_matrix(R_WO).as_quat()
    quaternions *= np.sign(quaternions @ quaternions[0])[:, None]  # one hemisphere (the object turns a few degrees)
    R_WO = Rotation.from_quat(_smoothed(quaternions, episode, half)).as_matrix()
    theta, p_WO = _smoothed(theta, episode, half), _smoothed(p_WO, episode, half)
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


def _confirmed(before: np.ndarray, after: np.ndarray, independent: float) -> bool:
    """The held-back losses fell by SIGNIFICANCE standard errors of their paired differences, of ``independent`` samples."""
    gain = before - after
    return bool(gain.mean() > SIGNIFICANCE * gain.std() / np.sqrt(independent))


def subspace_shift(prior: Callable[[np.ndarray], np.ndarray], middles: np.ndarray, motions: np.ndarray, learn: np.ndarray,
                   check: np.ndarray, independent: float) -> np.ndarray:  # fmt: skip
    """δ (n,) [rad]: the readings' shift at which the prior's columns span the joint motions the grasp made.

    A model taught with the encoders' zeros or the links wrong puts the grasp's subspace of
    joint motions at the wrong angles, an error that turns with the posture and that no
    constant ΔF on its F can follow. δ minimises the observed motions' squared part outside
    span N_m(Θ + δ), by Gauss-Newton (:data:`SHIFT_STEPS`) on the ``learn`` motions, and is
    kept where the ``check`` motions' parts fall by :data:`SIGNIFICANCE` standard errors;
    otherwise zero.

    Args:
        prior: Θ (M, n) ↦ the prior's N_m (M, n, 6).
        middles: Θ at the motions' middles (M, n) [rad].
        motions: their ΔΘ (M, n) [rad].
        learn: indices of the motions fitted.
        check: indices of the motions held back.
        independent: how many independent samples the held-back motions are.
    """

    def outside(shift, rows):  # (len(rows), n) each motion's part outside the prior's subspace at Θ + δ [rad]
        Q = np.linalg.qr(prior(middles[rows] + shift))[0]
        v = motions[rows]
        return v - np.einsum("kij,kj->ki", Q, np.einsum("kji,kj->ki", Q, v))

    n = middles.shape[1]
    shift = np.zeros(n)
    for _ in range(SHIFT_STEPS):
        now = outside(shift, learn)
        jacobian = np.stack([(now - outside(shift + SHIFT_DELTA * e, learn)).ravel() / SHIFT_DELTA for e in np.eye(n)], axis=1)
        shift = shift + np.linalg.lstsq(jacobian, now.ravel(), rcond=None)[0]
    before, after = (np.sum(outside(s, check) ** 2, axis=1) for s in (np.zeros(n), shift))
    return shift if _confirmed(before, after, independent) else np.zeros(n)


def held_out_start(t: np.ndarray) -> float:
    """The time [s] from which frames (of times t [s]) are held out: the last HELD_OUT_SHARE of them."""
    return t[0] + (t[-1] - t[0]) * (1 - HELD_OUT_SHARE)


def fit_forward_map(
    t: np.ndarray, theta: np.ndarray, R_WO: np.ndarray, p_WO: np.ndarray, sigma: np.ndarray, seed: int = 0,
    baseline: Callable[[np.ndarray, int], np.ndarray] | None = None, episode: np.ndarray | None = None,
    prior: Callable[[np.ndarray], np.ndarray] | None = None,
) -> ForwardMapFit:  # fmt: skip
    """Fit F on the windows starting in the first 1 − HELD_OUT_SHARE of the time, and measure it on the rest.

    Without a prior, F = F₀ + MLP(Θ), F₀ the least-squares constant, the MLP starting at
    zero and kept at the step best on the held-back windows (the fitted time's last fifth)
    where they confirm it (:data:`SIGNIFICANCE`). With one, F is the prior model's forward
    map plus a constant ΔF, the least-squares fit of what the prior leaves, kept only where
    the held-back windows confirm it: with no data, or data that say nothing the model does
    not, F is the model's. (A residual MLP of Θ on the prior extrapolated past the fitted
    postures: its inverse was up to 9× off the hand's on a linear hand of 12 joints.) The
    prior's subspace is shifted where the held-back joint motions confirm it
    (:func:`subspace_shift`, on the fitted time's motions at the windows' stride).

    Args:
        t: (K,) the frames' times [s].
        theta: (K, n) encoder readings at them [rad].
        R_WO: (K, 3, 3) the camera's orientations.
        p_WO: (K, 3) the camera's positions [m].
        sigma: (6,) the camera's σ per row of Δu (a window's two ends, each the mean of
            the frames over :data:`SMOOTHING_S`: √(2 / frames averaged) × a frame's) [m, rad].
        seed: the seed of the fit's random draws.
        baseline: optional callable (Θ (n,), index of the window's start frame) ↦ the SDF's
            model's F (6, n), for its held-out residual.
        episode: (K,) the collect episode of each frame (no motion is taken across two);
            default: one episode.
        prior: optional callable Θ (M, n) ↦ the prior model's N_m (M, n, 6), whose F = N_m⁺
            the fit corrects instead of fitting F₀ and the MLP.
    """
    episode = np.zeros(len(t), int) if episode is None else np.asarray(episode)
    middle, dtheta, du, first = _windows(t, theta, R_WO, p_WO, episode)
    cut = held_out_start(t)
    train, held = t[first] + WINDOW_S <= cut, t[first] >= cut
    mean, scale = middle[train].mean(0), middle[train].std(0) + 1e-9
    sigma = np.asarray(sigma, float)
    if prior is None:
        linear = np.linalg.lstsq(dtheta[train], du[train] / sigma, rcond=RCOND)[0].T
        base = np.broadcast_to(linear, (len(middle), *linear.shape))
    else:  # the residual on the prior's F of each window (rows in units of the camera's σ)
        linear = np.zeros((6, dtheta.shape[1]))
        base = np.linalg.pinv(prior(middle)) / sigma[:, None]
    span = max(1, int(round(SUBSPACE_WINDOW_S / np.median(np.diff(t)))))
    fitted = (t[span:] <= cut) & (episode[span:] == episode[:-span])
    fit = ForwardMapFit(None, linear, mean, scale, sigma, ((theta[span:] + theta[:-span]) / 2)[fitted],
                        (theta[span:] - theta[:-span])[fitted], windows=(int(train.sum()), int(held.sum())),
                        subspace_shift=np.zeros(theta.shape[1]))  # fmt: skip
    # Held back: the windows of the fitted time's last fifth, and fitted: those ending before it (windows
    # 0.05 s apart overlap their neighbours by 97 %, so a random fifth would hold back nothing).
    rows = np.flatnonzero(train)
    starts = t[first[rows]]
    check_from = starts.min() + (1 - HELD_OUT_SHARE) * (starts.max() - starts.min())
    check = rows[starts >= check_from]
    learn = rows[starts + WINDOW_S <= check_from]
    independent = max(1.0, (t[first[check]].max() - t[first[check]].min()) / WINDOW_S + 1.0)
    target = du / sigma  # rows in units of the camera's σ

    n = dtheta.shape[1]
    with torch.random.fork_rng(devices=[]):  # its initial weights from the fit's seed, the caller's draws left as they were
        torch.default_generator.manual_seed(seed)  # (the CPU's generator alone: no device is touched)
        model = _mlp((n, *FORWARD_HIDDEN, 6 * n))
    with torch.no_grad():  # start at F₀, or at the prior
        model[-1].weight.zero_()
        model[-1].bias.zero_()
    if prior is not None:  # a constant residual ΔF on the prior, kept where the held-back windows confirm it
        left = target - np.einsum("nij,nj->ni", base, dtheta)
        change = np.linalg.lstsq(dtheta[learn], left[learn], rcond=RCOND)[0].T
        before = np.mean(left[check] ** 2, axis=1)
        after = np.mean((left[check] - dtheta[check] @ change.T) ** 2, axis=1)
        if _confirmed(before, after, independent):
            fit.linear = change
        stride = max(1, int(round(STRIDE_S / np.median(np.diff(t)))))
        motion_rows = np.arange(len(fit.middles))[::stride]  # the motions at the windows' stride, and their start and end [s]
        motion_start, motion_end = t[:-span][fitted][::stride], t[span:][fitted][::stride]
        held_back = motion_start >= check_from
        if held_back.any():
            spread = motion_start[held_back].max() - motion_start[held_back].min()
            fit.subspace_shift = subspace_shift(prior, fit.middles, fit.motions, motion_rows[motion_end <= check_from], motion_rows[held_back],
                                                max(1.0, spread / SUBSPACE_WINDOW_S + 1.0))  # fmt: skip
    else:
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            F0 = torch.as_tensor(np.ascontiguousarray(base))

            def losses(part):  # each window's squared residual, in units of the camera's σ
                z = torch.as_tensor((middle[part] - mean) / scale)
                predicted = torch.einsum("nij,nj->ni", model(z).reshape(-1, 6, n) + F0[part], torch.as_tensor(dtheta[part]))
                return torch.mean((predicted - torch.as_tensor(target[part])) ** 2, dim=1)

            optimiser = torch.optim.Adam(model.parameters(), lr=FORWARD_RATE)
            with torch.no_grad():
                start_losses = losses(check).numpy()
            best = (float(start_losses.mean()), copy.deepcopy(model.state_dict()), 0)
            for step in range(1, FORWARD_STEPS + 1):
                optimiser.zero_grad()
                losses(learn).mean().backward()
                optimiser.step()
                if step % CHECK_EVERY == 0:
                    with torch.no_grad():
                        now = losses(check).numpy()
                    if now.mean() < best[0] and _confirmed(start_losses, now, independent):
                        best = (float(now.mean()), copy.deepcopy(model.state_dict()), step)
            model.load_state_dict(best[1])
            fit.mlp_steps = best[2]
        finally:
            torch.set_num_threads(threads)
    fit.model = model.eval()

    def residual(F):
        r = du[held] - np.einsum("nij,nj->ni", F, dtheta[held])
        return float(np.sqrt(np.mean(r[:, :3] ** 2))), float(np.sqrt(np.mean(r[:, 3:] ** 2)))

    fit.held_out_residual = residual(fit.forward(middle[held], None if prior is None else base[held] * sigma[:, None]))
    fit.held_out_motion = tuple(float(np.sqrt(np.mean(du[held][:, part] ** 2))) for part in (slice(0, 3), slice(3, 6)))
    if baseline is not None:
        fit.model_held_out_residual = residual(np.array([baseline(middle[k], first[k]) for k in np.flatnonzero(held)]))
    return fit


def patterns_from_logs(folder, seed: int = 0, seconds: float | None = None,
                       prior: Network | None = None) -> tuple[PatternSet, PatternSet, ForwardMapFit]:  # fmt: skip
    """Training and held-out patterns of the mapper from a collect folder (module docstring).

    Args:
        seconds: use only the first ``seconds`` of the logs (a learning curve); default: all.
        prior: learn the hand as a residual on this network's map (the hand's network taught
            by its model, or by a calibrated model): F is the inverse of its N(Θ) plus what
            the held-back windows confirm (:func:`fit_forward_map`'s ``prior``), and its
            inverse keeps the network's subspace of joint motions, at readings shifted by a
            δ the held-back motions confirm (:func:`subspace_shift`,
            :meth:`ForwardMapFit.inverse`), so that logs that say nothing new give the
            network's own patterns. Without, F and the subspace are the data's alone.

    Raises:
        ConfigError: the folder's data are missing or malformed, or too few frames; a
            prior of another hand, or one whose map is not a function of Θ alone.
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
    if prior is not None and prior.features != "joint":
        raise ConfigError(f"a prior network must map from the joint angles alone (feature set 'joint'), not {prior.features!r}")
    if prior is not None and prior.joints != kin.hand.n:
        raise ConfigError(f"the prior network maps to {prior.joints} joints; the logs are of a hand of {kin.hand.n}")
    t, theta, R_WO, p_WO = camera_frames(table, kin.hand.joint_names)
    episode = None  # (folders collected before episodes have no column: one episode)
    if "episode" in table:
        episode = table["episode"].to_numpy()[np.searchsorted(table["t [s]"].to_numpy(float), t, side="right") - 1]
    if t[-1] - t[0] < MINIMUM_S - 0.1:  # the last frames of a collect of MINIMUM_S seconds end a frame or two short
        raise ConfigError(f"{Path(folder)} holds {t[-1] - t[0]:.1f} s of camera frames; a network needs at least "
                          f"{MINIMUM_S:g} s of exploration")  # fmt: skip
    sensing = config.sensing
    averaged = 2 * smoothing_half(t) + 1  # the frames a window's end is the mean of
    sigma = np.sqrt(2 / averaged) * np.r_[np.full(3, sensing.camera_position_noise), np.full(3, sensing.camera_orientation_noise)]
    sigma = np.where(sigma > 0, sigma, 1e-4)

    poses = np.array([np.r_[p, RollPitchYaw(RotationMatrix(R)).vector()] for R, p in zip(R_WO, p_WO)])

    def baseline(theta_mid, k):  # the SDF's model: the inverse of its κ_h⁻¹Gᵀ at the window's start pose
        return np.linalg.pinv(kin.joint_map(theta_mid, poses[k]))

    fit = fit_forward_map(t, theta, R_WO, p_WO, sigma, seed, baseline=baseline, episode=episode,
                          prior=None if prior is None else prior.joint_maps)  # fmt: skip
    patterns = PatternConfig(trajectories=0, configurations=len(theta) * DISPLACEMENTS_PER_FRAME)
    scale = patterns.range_scale
    rng = np.random.default_rng([seed, 11])
    N = fit.inverse(theta, None if prior is None else prior.joint_maps)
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
                        "held_out_motion_m_rad": list(fit.held_out_motion),
                        "camera_sigma_m_rad": [float(sigma[0]), float(sigma[3])], "windows": list(fit.windows),
                        "window_s": WINDOW_S, "hidden": list(FORWARD_HIDDEN), "mlp_steps": fit.mlp_steps,
                        "subspace_shift_rad": fit.subspace_shift.tolist(),
                        "prior": None if prior is None else prior.metadata.get("prior_of", "the hand's network from its model"),
                        "seconds": time.perf_counter() - start},
        "environment": environment(),
    }  # fmt: skip
    train_set = PatternSet({k: v[~held_out] for k, v in arrays.items()}, metadata)
    test_set = PatternSet({k: v[held_out] for k, v in arrays.items()}, metadata)
    return train_set, test_set, fit


def base_network(folder, base: str | Path | None = None, calibration: str | Path | None = None, seed: int = 0, workers: int = 1,
                 progress: bool = False, out: str | Path = ".") -> Path:  # fmt: skip
    """The checkpoint a network from a collect folder's logs is fine-tuned from (and takes as its prior).

    - default: the network shipped for the logs' hand, taught by its model
      (:func:`~cybhand_drake.systems.neural.default_checkpoint`);
    - ``base``: that checkpoint, checked to be of the logs' hand;
    - ``calibration``: the hybrid's: a network taught by the calibrated model (the
      calibration's link lengths; its encoder zeros added to the patterns' joint angles,
      so that it reads the encoders as they read), made here with the shipped network's
      training and written to ``out/calibrated_model_network.npz``.

    Raises:
        ConfigError: both ``base`` and ``calibration``; a checkpoint or a calibration of
            another hand; an unreadable folder or file.
    """
    from cybhand_drake.calibration import read_sensors
    from cybhand_drake.calibration_file import encoder_zero
    from cybhand_drake.config import TrainingConfig
    from cybhand_drake.learning.patterns import generate_patterns
    from cybhand_drake.learning.training import check_base_hand, train
    from cybhand_drake.systems.neural import default_checkpoint

    if base is not None and calibration is not None:
        raise ConfigError("give a base network or a calibration to learn the residual of, not both")
    table, config, _ = read_sensors(folder)
    digest = model_digest(config.grasp.object, config.grasp.hand)
    if calibration is None:
        path = Path(base) if base is not None else default_checkpoint(config.grasp.hand)
        check_base_hand(path, digest)
        return path
    calibrated = dataclasses.replace(config, calibration=str(calibration), uncertainty=type(config.uncertainty)(), faults=())
    joints = sum(c.startswith("q_") and c.endswith("_reading [rad]") for c in table.columns)
    zero = encoder_zero(calibrated, joints)  # (reads the file: one made for another hand fails here, before the patterns)
    patterns = generate_patterns(PatternConfig(), scenario=calibrated, seed=seed, progress=progress, workers=workers)
    arrays = dict(patterns.arrays, theta=patterns.arrays["theta"] + zero)
    network = train(PatternSet(arrays, patterns.metadata), TrainingConfig(), seed=seed, progress=progress)
    network.metadata["prior_of"] = f"the model of calibration {Path(calibration).resolve()}"
    path = Path(out) / "calibrated_model_network.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    network.save(path)
    return path


def logs_patterns(folder, out, seed: int = 0, seconds: float | None = None, scratch: bool = False, base: str | Path | None = None,
                  calibration: str | Path | None = None, workers: int = 1, progress: bool = False) -> tuple[Path, Path, Path | None]:  # fmt: skip
    """What ``cybhand train --from-logs`` trains on: the pattern files written into ``out`` and the network it fine-tunes.

    Fine-tuned (the default): from :func:`base_network` (the hand's network, ``base``, or
    with ``calibration`` the hybrid's), which is the patterns' prior too. ``scratch``:
    from the logs alone, and from nothing. Says how well the forward map predicts the
    held-out windows on stderr with ``progress``.

    Returns:
        (training pattern file, held-out pattern file, the base checkpoint or None).

    Raises:
        ConfigError: see :func:`base_network` and :func:`patterns_from_logs`; ``scratch``
            with a ``base`` or ``calibration``.
    """
    from cybhand_drake.network import load_checkpoint

    if scratch and (base is not None or calibration is not None):
        raise ConfigError("--scratch learns from nothing; it takes no --base or --calibration")
    if not scratch:
        base = base_network(folder, base, calibration, seed, workers, progress, out)
    train_set, held_out, fit = patterns_from_logs(folder, seed, seconds, prior=None if base is None else load_checkpoint(base))
    paths = train_set.save(Path(out) / "patterns_train.npz"), held_out.save(Path(out) / "patterns_test.npz")
    if progress:
        (p, r), (p0, r0) = fit.held_out_residual, fit.model_held_out_residual
        print(f"forward map from {fit.windows[0]} windows of the logs; on {fit.windows[1]} held out it leaves "
              f"{1e3 * p:.3f} mm, {1e3 * r:.2f} mrad RMS (the SDF's model {1e3 * p0:.3f} mm, {1e3 * r0:.2f} mrad)", file=sys.stderr)  # fmt: skip
        if base is not None and not np.any(fit.linear) and not np.any(fit.subspace_shift):
            print("the held-back windows and motions confirm no change of the base network's map: the patterns are its own",
                  file=sys.stderr)  # fmt: skip
        elif base is None and fit.mlp_steps == 0:
            print("the logs fix no change of the forward map with the posture: it is one constant matrix, and the "
                  "network is good only near the postures explored", file=sys.stderr)  # fmt: skip
    return *paths, None if base is None else Path(base)
