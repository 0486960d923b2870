"""Figures of a closed-loop run, drawn from its logs (:func:`cybhand_drake.simulation.logs_frame`).

The first four are the analogue of Fig. 4 a–d of the CYBHAND paper:

* :func:`joint_displacement_figure`: Fig. 4-a, ΔΘ_h, the hand's joint angles relative to the initial grasp;
* :func:`object_error_figure`: Fig. 4-b, the object's Cartesian error and its rate;
* :func:`joint_torque_figure`: Fig. 4-c, the joint torques τ commanded (and applied, where the actuation changes them);
* :func:`object_velocity_figure`: Fig. 4-d, desired and actual object velocities.

and then :func:`friction_cone_figure` (contact forces against their Coulomb cones),
:func:`object_estimate_figure` (a filtered run's estimate against the truth, its ±3σ band, its NEES and identified load),
:func:`position_error_comparison_figure` (several runs on one plot), and
:func:`save_figures`, which writes them all as PNG files.

Every function takes the logs table (as returned by ``logs_frame`` or read back from
``logs.csv``) and returns a :class:`matplotlib.figure.Figure`. All quantities are in
the world (palm) frame W. Figures are drawn without pyplot, on the Agg canvas, and never shown.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from cybhand_drake.atomic import replacing
from cybhand_drake.errors import ResultsError
from cybhand_drake.metrics import rms, settled_errors

__all__ = [
    "FIGURES",
    "joint_displacement_figure",
    "object_error_figure",
    "joint_torque_figure",
    "object_velocity_figure",
    "object_estimate_figure",
    "friction_cone_figure",
    "position_error_comparison_figure",
    "save_figures",
]

AXES = "xyz"
AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")
#: Colours of a finger's joints, palm to tip, and of the fingers; line styles of the fingers (all cycled).
JOINT_COLORS = ("tab:purple", "tab:orange", "tab:cyan", "tab:olive", "tab:brown")
FINGER_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
FINGER_STYLES = ("-", "--", ":", "-.")
#: Scale factors from the logs' SI units to the plotted units.
UM_PER_M = 1e6
MM_PER_M = 1e3
URAD_PER_RAD = 1e6
DPI = 120
#: Shading of the start-up window that the error metrics leave out.
SETTLE_SHADE = dict(color="0.85", zorder=0)


def _require(logs: pd.DataFrame, columns) -> None:
    missing = [c for c in columns if c not in logs.columns]
    if missing:
        shown = ", ".join(repr(c) for c in missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise ResultsError(f"the logs lack column(s) {shown}; expected a table written by logs_frame")


def _column(logs: pd.DataFrame, name: str) -> np.ndarray:
    _require(logs, [name])
    return logs[name].to_numpy(dtype=float)


def finger_names(logs: pd.DataFrame) -> list[str]:
    """The fingers' names, in the hand's order, from the logs' ``f_NAME_normal [N]`` columns.

    Raises:
        ResultsError: the logs have no such columns.
    """
    suffix = "_normal [N]"
    names = [c[2 : -len(suffix)] for c in logs.columns if c.startswith("f_") and c.endswith(suffix)]
    if not names:
        raise ResultsError("the logs lack the fingertip force columns 'f_<finger>_normal [N]'; expected a table written by logs_frame")
    return names


def _cycled(values, i: int):
    return values[i % len(values)]


def _finger_joint_columns(logs: pd.DataFrame, prefix: str, unit: str) -> list[list[tuple[str, str]]]:
    """Per finger, the (joint label, column) of its joints, e.g. ("abduction", "q_finger_1_abduction [rad]")."""
    per_finger = []
    for finger in finger_names(logs):
        head = f"{prefix}_{finger}_"
        found = [
            (c[len(head) : -len(unit) - 1].replace("_", " "), c)
            for c in logs.columns
            if c.startswith(head) and c.endswith(f" {unit}") and not c.endswith((f"_measured {unit}", f"_commanded {unit}"))
        ]
        if len(found) < 3:
            raise ResultsError(f"the logs need a column '{head}<joint> {unit}' per joint of {finger} (3 or more), found {len(found)}")
        per_finger.append(found)
    return per_finger


def _time(logs: pd.DataFrame) -> np.ndarray:
    return _column(logs, "t [s]")


def _shade_settle(ax, settle_s: float, clipped: bool = False) -> None:
    if settle_s > 0:
        ax.axvspan(0.0, settle_s, **SETTLE_SHADE, label=f"start-up, {settle_s:g} s" + (" (off scale)" if clipped else ""))


def _fit_to_settled(ax, t: np.ndarray, series, settle_s: float) -> bool:
    """Fit the y-limits to the data after start-up, so the transient does not hide the rest.

    Returns:
        whether some start-up data now lie off the axes.
    """
    after = t >= settle_s
    if settle_s <= 0 or not np.any(after):
        return False
    values = np.concatenate([np.asarray(s)[after] for s in series])
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return False
    lo, hi = values.min(), values.max()
    pad = 0.1 * (hi - lo) if hi > lo else max(abs(hi), 1e-12)
    ax.set_ylim(lo - pad, hi + pad)
    everything = np.concatenate([np.asarray(s) for s in series])
    return bool(np.nanmin(everything) < lo - pad or np.nanmax(everything) > hi + pad)


def _per_finger_figure(logs: pd.DataFrame, prefix: str, unit: str, series, ylabel: str, title: str) -> Figure:
    """A grid of two columns, one panel per finger, with lines for each of its joints' ``prefix`` columns.

    Args:
        series: column name ↦ [(label suffix, values, line style)], the lines drawn
            for that joint, in its colour, labelled "<joint><suffix>".
    """
    t = _time(logs)
    columns = _finger_joint_columns(logs, prefix, unit)
    rows = (len(columns) + 1) // 2
    fig = Figure(figsize=(10, 3.25 * rows), dpi=DPI, layout="constrained")
    axes = fig.subplots(rows, 2, sharex=True, sharey=True, squeeze=False)
    for ax in axes.flat[len(columns) :]:
        ax.set_visible(False)
    for ax, finger, joints in zip(axes.flat, finger_names(logs), columns):
        for k, (label, column) in enumerate(joints):
            color = _cycled(JOINT_COLORS, k)
            for suffix, values, style in series(column):
                ax.plot(t, values, color=color, linestyle=style, label=f"{label}{suffix}")
        ax.set_title(finger.replace("_", " "))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small", ncols=1 + (len(ax.get_lines()) > 3))
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    fig.suptitle(title)
    return fig


def joint_displacement_figure(logs: pd.DataFrame) -> Figure:
    """Fig. 4-a: ΔΘ_h, each joint angle minus its value in the initial grasp (first log row).

    One panel per finger with its abduction, proximal and distal flexion joints [deg].
    """

    def series(column):
        q = _column(logs, column)
        return [("", np.degrees(q - q[0]), "-")]

    return _per_finger_figure(logs, "q", "[rad]", series, "ΔΘ [deg]", "Joint displacements from the initial grasp (Fig. 4-a)")


def joint_torque_figure(logs: pd.DataFrame) -> Figure:
    """Fig. 4-c: τ, the torque the controller commands at each joint [N·m], one panel per finger.

    Where the actuation (command hold, delay, motor lag, torque limit) makes the torque
    the plant receives differ from the command anywhere in the run, each joint has two
    lines: "<joint> commanded" (solid) and "<joint> applied" (dashed). In an ideal loop
    the two columns are equal and each joint has one line, "<joint>".
    """
    applied = [column for joints in _finger_joint_columns(logs, "tau", "[N*m]") for _, column in joints]
    commanded = {column: column.removesuffix(" [N*m]") + "_commanded [N*m]" for column in applied}
    _require(logs, commanded.values())
    command, torque = logs[list(commanded.values())].to_numpy(dtype=float), logs[applied].to_numpy(dtype=float)
    differ = not np.array_equal(command, torque, equal_nan=True)

    def series(column):
        command = _column(logs, commanded[column])
        if not differ:
            return [("", command, "-")]
        return [(" commanded", command, "-"), (" applied", _column(logs, column), "--")]

    title = (
        "Joint torques commanded by the controller (solid) and applied by the actuators (dashed) (Fig. 4-c)"
        if differ
        else "Joint torques commanded by the controller, applied as commanded (Fig. 4-c)"
    )
    return _per_finger_figure(logs, "tau", "[N*m]", series, "τ [N·m]", title)


def object_error_figure(logs: pd.DataFrame, settle_s: float = 0.0) -> Figure:
    """Fig. 4-b: the object's Cartesian error and its rate, in W.

    Four panels: position error e_p = p_WO_desired − p_WO per axis [µm]; its rate
    ė_p = v_WO_desired − v_WO [µm/s]; the orientation error angle, the angle of
    R_WO_desired R_WOᵀ [µrad]; and the angular-velocity error ω_WO_desired − ω_WO
    [µrad/s], the rate of the orientation error vector for small errors.

    The discrete plant's velocity is the mean over the step that ends at the sample
    (q_{k+1} = q_k + h v_{k+1}), half a step h behind the desired velocity sampled at
    the same time: the rate panels carry an offset of about a·h/2 for a desired
    acceleration a (some 8 µm/s on the paper's trajectory) that is not tracking error.

    Args:
        settle_s: start-up time [s] (the scenario's ``simulation.settle_s``); it is
            shaded, and the y-limits fit the data after it, so that the start-up
            transient does not flatten the rest. 0: show everything at full scale.
    """
    t = _time(logs)

    def twist_error(kind, unit, scale):
        return [
            (a, scale * (_column(logs, f"{kind}_{a}_desired {unit}") - _column(logs, f"{kind}_{a} {unit}"))) for a in AXES
        ]

    panels = {
        (0, 0): ("Position error p_d − p", "e_p [µm]", [(a, UM_PER_M * _column(logs, f"position_error_{a} [m]")) for a in AXES]),
        (0, 1): ("Position error rate v_d − v (v: mean over the last step)", "ė_p [µm/s]", twist_error("v_WO", "[m/s]", UM_PER_M)),
        (1, 0): ("Orientation error angle", "angle [µrad]", [("angle", URAD_PER_RAD * _column(logs, "orientation_error [rad]"))]),
        (1, 1): ("Angular velocity error ω_d − ω", "ω_d − ω [µrad/s]", twist_error("w_WO", "[rad/s]", URAD_PER_RAD)),
    }
    fig = Figure(figsize=(11, 7), dpi=DPI, layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for (i, j), (title, ylabel, series) in panels.items():
        ax = axes[i, j]
        for (label, values), color in zip(series, AXIS_COLORS if len(series) == 3 else ("k",)):
            ax.plot(t, values, color=color, label=label)
        clipped = _fit_to_settled(ax, t, [values for _, values in series], settle_s)
        _shade_settle(ax, settle_s, clipped)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Object Cartesian error and its rate, in W (Fig. 4-b)")
    return fig


def object_velocity_figure(logs: pd.DataFrame) -> Figure:
    """Fig. 4-d: desired (dashed) and actual (solid) object twist in W.

    Top: translational velocity v_WO per axis [mm/s]; bottom: angular velocity ω_WO [rad/s].
    """
    t = _time(logs)
    fig = Figure(figsize=(10, 6.5), dpi=DPI, layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for ax, kind, unit, scale, ylabel, title in (
        (axes[0], "v_WO", "[m/s]", MM_PER_M, "v_WO [mm/s]", "Translational velocity"),
        (axes[1], "w_WO", "[rad/s]", 1.0, "ω_WO [rad/s]", "Angular velocity"),
    ):
        for a, color in zip(AXES, AXIS_COLORS):
            ax.plot(t, scale * _column(logs, f"{kind}_{a}_desired {unit}"), "--", color=color, label=f"{a} desired")
            ax.plot(t, scale * _column(logs, f"{kind}_{a} {unit}"), "-", color=color, alpha=0.7, label=f"{a} actual")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", ncols=3, fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Desired and actual object velocity, in W (Fig. 4-d)")
    return fig


def friction_cone_figure(logs: pd.DataFrame, mu: float) -> Figure:
    """Contact forces against their Coulomb friction cones.

    Top row, one panel per finger: the tangential force f_t [N] against the normal
    force f_n [N] the fingertip presses on the object with, over the run, and the
    cone boundary f_t = μ·f_n (forces above it would slip). Bottom: the friction
    ratio f_t / (μ f_n) of each finger over time [-]; 1 is the cone boundary.

    Args:
        mu: the Coulomb friction coefficient of a fingertip–object pair [-], as in
            ``loop.hand.geometry.mu`` (:class:`cybhand_drake.hand.ContactGeometry`).
    """
    if not np.isfinite(mu) or mu <= 0:
        raise ResultsError(f"the friction coefficient mu must be positive, got {mu}")
    t = _time(logs)
    fig = Figure(figsize=(12, 7), dpi=DPI, layout="constrained")
    fingers = finger_names(logs)
    grid = fig.add_gridspec(2, len(fingers), height_ratios=(1.2, 1))
    normal = [_column(logs, f"f_{f}_normal [N]") for f in fingers]
    tangential = [_column(logs, f"f_{f}_tangential [N]") for f in fingers]
    ratio = [_column(logs, f"friction_ratio_{f} [-]") for f in fingers]
    f_max = 1.15 * max(float(np.nanmax(n)) if len(n) else 0.0 for n in normal) or 1.0
    for i, (finger, f_n, f_t) in enumerate(zip(fingers, normal, tangential)):
        color = _cycled(FINGER_COLORS, i)
        ax = fig.add_subplot(grid[0, i], sharey=fig.axes[0] if i else None)
        ax.fill_between([0, f_max], [0, mu * f_max], mu * f_max, color="0.9", label="outside cone")
        ax.plot([0, f_max], [0, mu * f_max], "k--", label=f"μ·f_n, μ = {mu:.2f}")
        ax.plot(f_n, f_t, color=color, label="f_t vs f_n")
        ax.set_xlim(0, f_max)
        ax.set_ylim(0, mu * f_max)
        ax.set_title(finger.replace("_", " "))
        ax.set_xlabel("normal force f_n [N]")
        ax.grid(True, alpha=0.3)
        if i == 0:
            ax.set_ylabel("tangential force f_t [N]")
            ax.legend(loc="upper left", fontsize="small")
    ax = fig.add_subplot(grid[1, :])
    # Line styles tell apart fingers whose ratios coincide (symmetric grasps).
    for i, (finger, r) in enumerate(zip(fingers, ratio)):
        ax.plot(t, r, color=_cycled(FINGER_COLORS, i), linestyle=_cycled(FINGER_STYLES, i), label=finger.replace("_", " "))
    ax.axhline(1.0, color="k", linewidth=2, alpha=0.6, label="cone boundary (slip)")
    ax.set_ylim(0, 1.1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("f_t / (μ f_n) [-]")
    ax.set_title("Friction ratio")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", ncols=5, fontsize="small")
    fig.suptitle("Fingertip forces against their friction cones")
    return fig


def position_error_comparison_figure(runs: dict[str, pd.DataFrame], settle_s: float = 0.0) -> Figure:
    """The object position error ‖p_WO_desired − p_WO‖ [µm] of several runs on one log-scale plot.

    Args:
        runs: run name (e.g. "analytic", "neural") → its logs.
        settle_s: start-up time [s] left out of the RMS error given in each legend
            entry, as in the run metrics (:func:`cybhand_drake.metrics.compute_metrics`).
    """
    if not runs:
        raise ResultsError("no runs to compare: pass a dict of run name -> logs")
    fig = Figure(figsize=(10, 4.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    for name, logs in runs.items():
        t = _time(logs)
        error = _column(logs, "position_error [m]")
        position, _ = settled_errors(logs, settle_s)
        # An exactly zero error (the first sample) has no place on a log axis.
        ax.plot(t, np.where(error > 0, UM_PER_M * error, np.nan), label=f"{name} (RMS {UM_PER_M * rms(position):.3g} µm for t ≥ {settle_s:g} s)")
    _shade_settle(ax, settle_s)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("‖p_d − p‖ [µm]")
    ax.set_title("Object position error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    return fig


def object_estimate_figure(logs: pd.DataFrame, settle_s: float = 0.0) -> Figure | None:
    """What the object-state filter believed against the truth, with its own ±3σ band; None for a run without the filter.

    Four panels: the estimated position's error p̂ − p per axis [mm] and the
    rotation's δθ (R = exp([δθ]×) R̂) per axis [mrad], each in the band ±3σ the filter
    gave itself; the pose's NEES against its χ²(6) 95 % band; the identified mass
    [g] (±σ) and centre of mass [mm] in O. The estimate is the one the controller
    read at its last update, against the true pose of that instant.
    """
    from cybhand_drake.metrics import NEES_BAND

    if "pose_estimate_nees [-]" not in logs:
        return None
    t = _time(logs)
    fig = Figure(figsize=(11, 7), dpi=DPI, layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for ax, quantity, scale, name, unit, si in (
        (axes[0, 0], "p_WO", MM_PER_M, "Position estimate p̂ − p", "[mm]", "m"),
        (axes[0, 1], "rotation", 1e3, "Rotation estimate δθ (R̂ against R)", "[mrad]", "rad"),
    ):
        for axis, color in zip(AXES, AXIS_COLORS):
            band = 3 * scale * _column(logs, f"sigma_{quantity}_{axis}_estimated [{si}]")
            ax.fill_between(t, -band, band, color=color, alpha=0.12, linewidth=0)
            ax.plot(t, scale * _column(logs, f"{quantity}_{axis}_estimate_error [{si}]"), color=color, label=axis)
        _shade_settle(ax, settle_s)
        ax.set_title(f"{name}, and ±3σ of the filter")
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    ax = axes[1, 0]
    ax.semilogy(t, np.maximum(_column(logs, "pose_estimate_nees [-]"), 0.1), color="k", linewidth=0.6, label="NEES")
    for bound in NEES_BAND:
        ax.axhline(bound, color="tab:red", linestyle="--", linewidth=1)
    _shade_settle(ax, settle_s)
    ax.set_title("Pose NEES and its χ²(6) 95 % band")
    ax.set_ylabel("NEES [-]")
    ax.grid(True, which="both", alpha=0.3)
    ax = axes[1, 1]
    mass, sd = 1e3 * _column(logs, "object_mass_identified [kg]"), 1e3 * _column(logs, "object_mass_identified_sd [kg]")
    ax.fill_between(t, mass - sd, mass + sd, color="k", alpha=0.15, linewidth=0)
    ax.plot(t, mass, color="k", label="mass")
    ax.set_ylabel("identified mass [g] (±σ)")
    ax.set_title("Identified load")
    twin = ax.twinx()
    for axis, color in zip(AXES, AXIS_COLORS):
        label = f"c_{axis}" + (" (makes no moment against gravity: unseen)" if axis == "z" else "")
        twin.plot(t, MM_PER_M * _column(logs, f"object_com_{axis}_identified [m]"), color=color, linestyle="--", label=label)
    twin.set_ylabel("identified centre of mass in O [mm]")
    twin.legend(loc="lower right", fontsize="small")
    ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("What the controller believed of the object (object-state filter)")
    return fig


#: File name (without .png) → how to draw it from (logs, mu, settle_s); a drawing of None is not written.
FIGURES = {
    "fig4a_joint_displacements": lambda logs, mu, settle_s: joint_displacement_figure(logs),
    "fig4b_object_error": lambda logs, mu, settle_s: object_error_figure(logs, settle_s),
    "fig4c_joint_torques": lambda logs, mu, settle_s: joint_torque_figure(logs),
    "fig4d_object_velocity": lambda logs, mu, settle_s: object_velocity_figure(logs),
    "friction_cones": lambda logs, mu, settle_s: friction_cone_figure(logs, mu),
    "object_estimate": lambda logs, mu, settle_s: object_estimate_figure(logs, settle_s),
}


def save_figures(logs: pd.DataFrame, out_dir: str | Path, *, mu: float, settle_s: float = 0.0) -> list[Path]:
    """Write every figure of :data:`FIGURES` as ``<name>.png`` into ``out_dir``.

    Args:
        logs: the run's logs.
        out_dir: output folder; its parent folder must exist.
        mu: fingertip–object friction coefficient [-] (``loop.hand.geometry.mu``).
        settle_s: start-up time [s] (``config.simulation.settle_s``).

    Returns:
        the files written.

    Raises:
        ResultsError: the logs lack a column, or ``out_dir`` cannot be made.
    """
    out = Path(out_dir)
    if not out.parent.is_dir():
        raise ResultsError(f"cannot write figures into {out}: folder {out.parent} does not exist")
    if out.exists() and not out.is_dir():
        raise ResultsError(f"cannot write figures into {out}: it is a file")
    figures = {name: draw(logs, mu, settle_s) for name, draw in FIGURES.items()}  # all drawn before any is written
    figures = {name: fig for name, fig in figures.items() if fig is not None}
    out.mkdir(exist_ok=True)
    paths = []
    for name, fig in figures.items():
        path = out / f"{name}.png"
        with replacing(path) as tmp:
            fig.savefig(tmp)
        paths.append(path)
    return paths
