"""Figures of the neural mapper, analogues of the paper's Fig. 3, and its learning curves.

- (a) training patterns: the object displacement Δu and joint displacement ΔΘ of a
  few training trajectories, pattern by pattern;
- (b) the error histogram of an output joint on held-out trajectories;
- (c, d) predicted against actual displacement of θ_22 and θ_13 on a held-out
  trajectory;
- the training and validation error per epoch.

Joints are named θ_fj: finger f, joint j from the palm (the default hand's 1 abduction, 2 proximal, 3 distal).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cybhand_drake.atomic import replacing
from cybhand_drake.network import Network, joint_names, state_features
from cybhand_drake.learning.patterns import PatternSet

__all__ = ["patterns_figure", "error_histogram_figure", "prediction_figure", "learning_curve_figure", "save_training_figures"]

DPI = 120
MICRO = 1e6
#: The output joints of the paper's Fig. 3-c, d (its caption; the text names θ_11 and θ_33).
SHOWN_JOINTS = ("theta_22", "theta_13")
POSE_LABELS = ("x", "y", "z", "roll", "pitch", "yaw")


def _joint(name: str, patterns: PatternSet) -> int:
    """The column of joint ``name`` (theta_<finger><joint>) in the patterns, their fingers' joint counts as they record them."""
    counts = patterns.metadata.get("joint_counts")
    n = patterns.arrays["dtheta"].shape[1]
    return joint_names(n, tuple(counts) if counts else 3).index(name)


def _label(name: str) -> str:
    return f"θ$_{{{name[-2:]}}}$"


def patterns_figure(patterns: PatternSet, trajectories: int = 3) -> Figure:
    """Fig. 3-a: Δu (translation [µm], rotation [µrad]) and ΔΘ [µrad] of the first training trajectories."""
    a = patterns.arrays
    rows = np.flatnonzero((a["group"] >= 0) & (a["group"] < trajectories))
    fig = Figure(figsize=(10, 7), dpi=DPI, layout="constrained")
    ax_t, ax_r, ax_j = fig.subplots(3, 1, sharex=True)
    index = np.arange(len(rows))
    for k in range(3):
        ax_t.plot(index, a["du"][rows, k] * MICRO, label=f"Δ{POSE_LABELS[k]}")
        ax_r.plot(index, a["du"][rows, 3 + k] * MICRO, label=f"Δr$_{POSE_LABELS[k][0]}$")
    n = a["dtheta"].shape[1]
    for j in range(n):
        ax_j.plot(index, a["dtheta"][rows, j] * MICRO, lw=0.8)
    for boundary in np.flatnonzero(np.diff(a["group"][rows])) + 0.5:
        for ax in (ax_t, ax_r, ax_j):
            ax.axvline(boundary, color="0.6", lw=0.8, ls="--")
    ax_t.set_ylabel("Δp [µm]")
    ax_r.set_ylabel("Δr [µrad]")
    ax_j.set_ylabel(f"ΔΘ [µrad] ({n} joints)")
    ax_j.set_xlabel("pattern")
    ax_t.legend(ncol=3, fontsize="small")
    ax_r.legend(ncol=3, fontsize="small")
    dt = patterns.metadata.get("patterns", {}).get("time_step")
    fig.suptitle(f"(a) training patterns: {trajectories} trajectories, one pattern every {dt} s (dashed: next trajectory)")
    return fig


def _predictions(network: Network, patterns: PatternSet) -> np.ndarray:
    a = patterns.arrays
    return network.predict(state_features(network.features, a), a["du"])


def error_histogram_figure(networks: dict[str, Network], patterns: PatternSet, joint: str = "theta_33") -> Figure:
    """Fig. 3-b: histogram of the error of one output joint [µrad] on held-out patterns, per network."""
    j = _joint(joint, patterns)
    fig = Figure(figsize=(7, 4.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    errors = {name: (_predictions(net, patterns)[:, j] - patterns.arrays["dtheta"][:, j]) * MICRO for name, net in networks.items()}
    span = max(np.percentile(np.abs(e), 99.5) for e in errors.values())
    bins = np.linspace(-span, span, 81)
    for name, e in errors.items():
        ax.hist(e, bins=bins, histtype="step", lw=1.5, label=f"{name}: RMS {np.sqrt(np.mean(e**2)):.3g} µrad")
    ax.axvline(0, color="k", lw=0.8)
    scale = np.sqrt(np.mean(patterns.arrays["dtheta"][:, j] ** 2)) * MICRO
    ax.set_xlabel(f"error of {_label(joint)} [µrad]  (RMS of {_label(joint)} itself: {scale:.3g} µrad)")
    ax.set_ylabel("patterns")
    ax.set_title(f"(b) error histogram of output {_label(joint)} on {len(patterns)} held-out patterns")
    ax.legend()
    return fig


def prediction_figure(networks: dict[str, Network], patterns: PatternSet, trajectory: int = 0) -> Figure:
    """Fig. 3-c, d: predicted and actual ΔΘ of θ_22 and θ_13 [µrad] along one held-out trajectory."""
    rows = np.flatnonzero(patterns.arrays["group"] == trajectory)
    subset = patterns.subset(rows)
    dt = patterns.metadata.get("patterns", {}).get("time_step", 1.0)
    t = np.arange(len(rows)) * dt
    fig = Figure(figsize=(11, 4.5), dpi=DPI, layout="constrained")
    axes = fig.subplots(1, 2)
    predictions = {name: _predictions(net, subset) for name, net in networks.items()}
    for ax, joint, letter in zip(axes, SHOWN_JOINTS, "cd"):
        j = _joint(joint, subset)
        ax.plot(t, subset.arrays["dtheta"][:, j] * MICRO, color="k", lw=2.5, alpha=0.4, label="actual (inverse Jacobian)")
        for name, predicted in predictions.items():
            ax.plot(t, predicted[:, j] * MICRO, lw=1, label=f"{name} network")
        ax.set_xlabel("time along the trajectory [s]")
        ax.set_ylabel(f"Δ{_label(joint)} per step [µrad]")
        ax.set_title(f"({letter}) {_label(joint)}, untrained trajectory")
        ax.legend(fontsize="small")
    known = patterns.metadata.get("trajectories") or []
    if trajectory < len(known):
        params = known[trajectory]
        amp = params["amplitude"]
        fig.suptitle(
            f"{params['kind']}, period {params['period']:.2f} s, amplitude "
            f"({', '.join(f'{v * 1e3:.1f}' for v in amp[:3])}) mm, ({', '.join(f'{v * 1e3:.0f}' for v in amp[3:])}) mrad"
        )
    return fig


def learning_curve_figure(networks: dict[str, Network]) -> Figure:
    """Training and validation MSE (Eq. 15) per epoch [rad²], per network."""
    fig = Figure(figsize=(7, 4.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    for name, net in networks.items():
        history = net.metadata.get("history", [])
        epochs = [h["epoch"] for h in history]
        line = ax.semilogy(epochs, [h["train_mse_rad2"] for h in history], label=f"{name}: training")[0]
        ax.semilogy(epochs, [h["validation_mse_rad2"] for h in history], ls="--", color=line.get_color(), label=f"{name}: validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE of Eq. 15 [rad²]")
    ax.set_title("learning curves")
    ax.legend()
    return fig


def save_training_figures(networks: dict[str, Network], train: PatternSet, held_out: PatternSet, out_dir) -> list[Path]:
    """Write fig3a_patterns.png, fig3b_error_histogram.png, fig3cd_predictions.png, learning_curves.png."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "fig3a_patterns.png": patterns_figure(train),
        "fig3b_error_histogram.png": error_histogram_figure(networks, held_out),
        "fig3cd_predictions.png": prediction_figure(networks, held_out),
        "learning_curves.png": learning_curve_figure(networks),
    }
    paths = []
    for name, fig in figures.items():
        with replacing(out / name) as tmp:
            fig.savefig(tmp)
        paths.append(out / name)
    return paths
