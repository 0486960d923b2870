"""Figures of the linear analysis: eigenvalues, gain-sweep stability map, Bode plot, step
response, and the linear prediction against the nonlinear loop.

Each function draws on a new matplotlib figure (Agg backend), saves it when given a
path, and returns the figure.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cybhand_drake.analysis.linearize import LinearModel  # noqa: E402
from cybhand_drake.atomic import replacing  # noqa: E402
from cybhand_drake.analysis.stability import GainSweep, StabilityReport  # noqa: E402

__all__ = ["plot_eigenvalues", "plot_stability_map", "plot_bode", "plot_step_response", "plot_linear_check"]

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
#: Scale factors from SI to the plotted units.
UM_PER_M = 1e6
URAD_PER_RAD = 1e6


def _save(fig, path):
    if path is not None:
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=130, bbox_inches="tight")
    return fig


def _require_pose_model(model: LinearModel, name: str) -> None:
    if model.input_name != "object_pose_offset" or model.output_name != "object_pose":
        raise ValueError(f"{name} needs a model from object_pose_offset to object_pose")


def plot_eigenvalues(report: StabilityReport, dt: float, path=None):
    """Per-step eigenvalues on the unit circle, and a zoom on λ ≈ 1 with the slow modes."""
    lam = report.eigenvalues
    fig, (ax_all, ax_zoom) = plt.subplots(1, 2, figsize=(11, 5))
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    for ax in (ax_all, ax_zoom):
        ax.plot(circle.real, circle.imag, "k-", lw=0.8, label="|λ| = 1")
        ax.scatter(lam[~report.neutral].real, lam[~report.neutral].imag, s=18, marker="x", color="C0", label="regulated modes")
        ax.scatter(lam[report.neutral].real, lam[report.neutral].imag, s=30, facecolors="none", edgecolors="C3",
                   label=f"neutral modes ({int(report.neutral.sum())})")
        ax.set_xlabel("Re λ (per step)")
        ax.set_ylabel("Im λ (per step)")
        ax.grid(True, alpha=0.3)
    ax_all.set_aspect("equal")
    ax_all.set_title(f"closed-loop eigenvalues, dt = {dt * 1e3:g} ms (ρ regulated = {report.spectral_radius_regulated:.5f})")
    slow = lam[np.abs(lam - 1) < 0.15]
    half = max(0.02, float(np.max(np.abs(slow - 1))) * 1.1) if slow.size else 0.05
    ax_zoom.set_xlim(1 - half, 1 + half / 4)
    ax_zoom.set_ylim(-half / 1.5, half / 1.5)
    ax_zoom.set_title("zoom on λ = 1 (slow modes)")
    ax_all.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _log_edges(values):
    """Cell edges, geometric midpoints, around log-spaced grid values."""
    v = np.log10(np.asarray(values, float))
    mid = (v[1:] + v[:-1]) / 2 if v.size > 1 else np.array([])
    first = v[0] - (mid[0] - v[0] if mid.size else 0.5)
    last = v[-1] + (v[-1] - mid[-1] if mid.size else 0.5)
    return 10 ** np.r_[first, mid, last]


def plot_stability_map(sweep: GainSweep, dt: float, *, default: tuple[float, float] | None = None, path=None):
    """Slowest regulated rate ln(ρ)/dt over Kp × Kd, each cell marked S (stable) or U.

    Args:
        dt: the model's time step [s].
        default: optional (Kp, Kd) of the scenario, marked.
    """
    from matplotlib.colors import SymLogNorm

    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    rate = np.log(sweep.spectral_radius) / dt
    limit = max(float(np.abs(rate).max()), 1.0)
    mesh = ax.pcolormesh(_log_edges(sweep.kd), _log_edges(sweep.kp), rate, cmap="coolwarm",
                         norm=SymLogNorm(linthresh=0.1, vmin=-limit, vmax=limit))
    fig.colorbar(mesh, ax=ax).set_label("slowest regulated mode, ln(ρ)/dt [1/s]  (< 0 decays)")
    for i, kp in enumerate(sweep.kp):
        for j, kd in enumerate(sweep.kd):
            ax.text(kd, kp, "S" if sweep.stable[i, j] else "U", ha="center", va="center", fontsize=10,
                    fontweight="bold", color="k" if sweep.stable[i, j] else "darkred")
    if default is not None:
        ax.plot(default[1], default[0], "k*", ms=16, mfc="none", label="scenario gains")
        ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Kd [1/s]")
    ax.set_ylabel("Kp [1/s²]")
    ax.set_title(f"stability over Kp × Kd (all six axes), Ki = {sweep.ki[0]:g} 1/s³, dt = {dt * 1e3:g} ms")
    fig.tight_layout()
    return _save(fig, path)


def plot_bode(model: LinearModel, *, path=None, num: int = 500):
    """Bode plot of desired pose → actual pose, the six diagonal channels."""
    _require_pose_model(model, "plot_bode")
    system = model.to_control()
    omega = np.logspace(-1, np.log10(np.pi / model.dt) - 1e-3, num)
    response = system(np.exp(1j * omega * model.dt))
    f = omega / (2 * np.pi)
    fig, (ax_mag, ax_phase) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for j, axis in enumerate(AXES):
        h = response[j, j]
        style = "-" if j < 3 else "--"
        ax_mag.semilogx(f, 20 * np.log10(np.abs(h)), style, label=f"{axis}_desired → {axis}")
        ax_phase.semilogx(f, np.degrees(np.unwrap(np.angle(h))), style)
    ax_mag.axhline(-3, color="k", lw=0.6, ls=":")
    ax_mag.set_ylabel("magnitude [dB]")
    ax_mag.set_title(f"object pose in → object pose out (discrete, dt = {model.dt * 1e3:g} ms; Nyquist {0.5 / model.dt:g} Hz)")
    ax_mag.legend(fontsize=8, ncol=2)
    ax_phase.set_ylabel("phase [deg]")
    ax_phase.set_xlabel("frequency [Hz]")
    for ax in (ax_mag, ax_phase):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_step_response(model: LinearModel, *, duration: float = 0.3, path=None):
    """Unit step of each desired pose axis → the same actual axis, from the linear model (python-control).

    The response is per unit of the step ([m/m] for x, y, z and [rad/rad] for the
    rotations), so 1 is the commanded value.

    Args:
        duration: length of the response [s].
    """
    import control

    _require_pose_model(model, "plot_step_response")
    system = model.to_control()
    t = np.arange(0.0, duration + model.dt / 2, model.dt)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j, axis in enumerate(AXES):
        response = control.step_response(system[j, j], T=t)
        ax.plot(response.time * 1e3, np.ravel(response.outputs), "-" if j < 3 else "--", label=f"{axis}_desired → {axis}")
    ax.axhline(1.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("response per unit step [-]")
    ax.set_title(f"step response of the object pose (linear model, dt = {model.dt * 1e3:g} ms)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def plot_linear_check(model: LinearModel, predicted: np.ndarray, nonlinear: np.ndarray, *, path=None):
    """The object pose after a perturbation: linear prediction (dashed) against the nonlinear loop (solid).

    Args:
        model: the linear model (output ``object_pose``: p_WO [m], then δθ_WO [rad]).
        predicted: (k, 6) from :meth:`~cybhand_drake.analysis.linearize.LinearModel.predict`.
        nonlinear: (k, 6), :func:`~cybhand_drake.analysis.linearize.nonlinear_response` times Cᵀ.
    """
    if model.output_name != "object_pose":
        raise ValueError("plot_linear_check needs a model whose output is object_pose")
    predicted, nonlinear = np.asarray(predicted, float), np.asarray(nonlinear, float)
    t = np.arange(len(predicted)) * model.dt * 1e3
    fig, (ax_p, ax_r) = plt.subplots(1, 2, figsize=(11, 4))
    for ax, block, scale, unit, name in ((ax_p, slice(0, 3), UM_PER_M, "µm", "δp_WO"), (ax_r, slice(3, 6), URAD_PER_RAD, "µrad", "δθ_WO")):
        for k, axis in zip(range(6)[block], "xyz"):
            line = ax.plot(t, scale * nonlinear[:, k], label=f"{axis} nonlinear")[0]
            ax.plot(t, scale * predicted[:, k], "--", color=line.get_color(), label=f"{axis} linear")
        ax.set_xlabel("time [ms]")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
    worst = np.abs(predicted - nonlinear).max(axis=0)
    fig.suptitle(f"linear prediction against the nonlinear loop: largest gap {UM_PER_M * worst[:3].max():.3g} µm, "
                 f"{URAD_PER_RAD * worst[3:].max():.3g} µrad")
    fig.tight_layout()
    return _save(fig, path)
