"""The calibration from the hand's own logs, measured: a learning curve and the models side by side.

:func:`run` does what ``benchmarks/calibration.py`` and ``cybhand reproduce`` report:

1. :func:`~cybhand_drake.calibration.collect` on ``miscalibrated`` (the realistic hand,
   links 3 %, encoder offsets 0.02 rad) for the longest exploration of the curve.
2. :func:`~cybhand_drake.calibration.calibrate` of its first T seconds, for each T of
   the curve, and ``cybhand train --from-logs`` of the same where T is long enough
   (both timed).
3. Every model (the SDF's, each calibration, the shipped network taught by the model,
   each network taught by the hand, in the mapper and in the filter's kinematics:
   :data:`NETWORK_MODEL`) on ``miscalibrated`` (camera) and
   ``miscalibrated_occluded`` (camera lost from 1 s on), on the paper's trajectory and
   two not in the exploration: RMS and max position error, RMS orientation error,
   internal-force error, pose-estimate error.
4. Every model's map N (object motion → joint motion) against the simulated hand's own
   at the postures the SDF's model's runs pass through (:func:`map_errors`: the truth,
   for evaluation only): how far each is from the hand, apart from how a closed loop
   happens to tolerate it.

It writes ``OUT/calibration/`` (the collect folder and the calibrations),
``OUT/calibration.json``, ``OUT/calibration.md`` and ``OUT/calibration.png``.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from cybhand_drake.atomic import replacing, write_json, write_text
from cybhand_drake.calibration import calibrate, collect, comparison_table, load_calibration
from cybhand_drake.config import TrajectoryConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.hands import DEFAULT_HAND
from cybhand_drake.network import load_checkpoint
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.simulation import environment, simulate
from cybhand_drake.systems.neural import OutOfDistributionWarning
from cybhand_drake.systems.sensing import draw_encoder_harmonics, periodic_error

__all__ = ["DURATION", "METRICS", "NETWORK_MODEL", "SCENARIOS", "TRAJECTORIES", "curve_table", "figure", "map_errors", "maps_table", "markdown", "over_seeds", "run", "side_by_side"]

#: The trajectories: the paper's, and two the exploration did not draw (amplitudes [m, rad], period [s]).
TRAJECTORIES = {
    "paper": TrajectoryConfig(),
    "x and roll, 3 s": TrajectoryConfig(amplitude=(0.008, 0.0, 0.0, 0.05, 0.0, 0.0), period=3.0),
    "z and yaw, 4 s": TrajectoryConfig(amplitude=(0.0, 0.0, 0.012, 0.0, 0.0, 0.06), period=4.0),
}
#: The study's evaluation scenarios: label → the shipped scenario, of a hand (:data:`HANDS`): its name, or with the camera lost.
SCENARIOS = {"camera": "{}", "camera lost at 1 s": "{}_occluded"}
#: The hands the study collects on and compares on (shipped scenarios, each with a ``_occluded`` twin): the miscalibrated
#: one, whose errors a kinematic calibration expresses, and the unmodelled one, with errors that none does.
HANDS = ("miscalibrated", "unmodelled")
#: The networks learned from the hand's logs along the curve: label → ``cybhand train --from-logs`` options ({calibration}: the
#: calibration of the same seconds). Fine-tuned from the network taught by the model (the default), from the network taught
#: by the calibrated model (the hybrid), and from nothing.
LEARNERS = {"fine-tuned network": (), "hybrid": ("--calibration", "{calibration}"), "network from nothing": ("--scratch",)}
#: What a network model changes in the scenario: the mapper, and the object-state filter's kinematics (the pose the
#: network's forward map integrates from the joints, in place of the SDF's contact distances: a learned model serves the
#: whole loop, as a calibration does).
NETWORK_MODEL = {"controller": "neural", "sensing": {"filter_kinematics": "network"}}
#: Simulated time of every comparison run [s].
DURATION = 10.0
#: The longest run of the study's collect [s] (``collect``'s ``episode``): the hand grasps again every
#: minute. At a fixed 2 N squeeze the default hand's grasp crept 3 mm a minute and dropped the
#: object after about 225 s; at its balanced squeeze one 600 s episode holds, and the episodes
#: are kept so that the study's figures stay comparable.
COLLECT_EPISODE_S = 60.0
#: The figures the study's tables show: metric → (its column's label, the scale from the metric's unit).
METRICS = {
    "rms_position_error_m": ("RMS position [mm]", 1e3),
    "max_position_error_m": ("max position [mm]", 1e3),
    "rms_orientation_error_rad": ("RMS orientation [mrad]", 1e3),
    "rms_internal_force_error_n": ("internal force [N]", 1.0),
    "pose_estimate_rms_error_m": ("pose estimate [mm]", 1e3),
}


def _scenario(name: str, hand: str):
    """A shipped scenario on ``hand``."""
    config = resolve_scenario(name)
    return dataclasses.replace(config, grasp=dataclasses.replace(config.grasp, hand=hand))


#: The SDF's model's runs whose postures the maps are compared at, and the time between those postures [s].
POSTURE_RUNS, POSTURE_EVERY_S = ("camera", "SDF (nominal)"), 0.1
POSE_COLUMNS = ["p_WO_x [m]", "p_WO_y [m]", "p_WO_z [m]", "roll [rad]", "pitch [rad]", "yaw [rad]"]


def _run(task) -> dict:
    """One comparison run: (scenario label, trajectory, model, its changes, duration [s], hand, family, noise seed) → its row.

    A change whose value is a dict changes fields of that section (``{"sensing": {...}}``); any other sets the field.
    """
    scenario, trajectory, model, changes, duration, hand, family, noise_seed = task
    config = _scenario(SCENARIOS[scenario].format(family), hand)
    changes = {k: dataclasses.replace(getattr(config, k), **v) if isinstance(v, dict) else v for k, v in changes.items()}
    config = dataclasses.replace(config, trajectory=TRAJECTORIES[trajectory], **changes, noise_seed=noise_seed,
                                 simulation=dataclasses.replace(config.simulation, duration=duration))  # fmt: skip
    loop = build_closed_loop(config)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutOfDistributionWarning)
        result = simulate(loop)
    row = {"scenario": scenario, "trajectory": trajectory, "model": model, "noise_seed": config.sensor_seed, "status": result.status,
           **{k: result.metrics.get(k) for k in METRICS}}  # fmt: skip
    if (scenario, model) == POSTURE_RUNS and noise_seed == config.seed:  # the true joint angles [rad] and object poses [m, rad] it passed through
        logs = result.logs[result.logs["t [s]"] >= config.simulation.settle_s]
        logs = logs.iloc[:: max(1, int(round(POSTURE_EVERY_S / np.median(np.diff(logs["t [s]"])))))]
        row["postures"] = {"theta": logs[[f"q_{n} [rad]" for n in loop.hand.joint_names]].to_numpy().tolist(),
                           "pose": logs[POSE_COLUMNS].to_numpy().tolist()}  # fmt: skip
    return row


def over_seeds(rows: list[dict]) -> dict:
    """One comparison's runs at several noise seeds as one row: each metric's mean, and the runs themselves (``seeds``).

    The status is ``ok`` if every run held the object, else the first other one with how
    many of the runs it ended (a dropped run's figures are those up to the drop).
    """
    failed = [r["status"] for r in rows if r["status"] != "ok"]
    status = "ok" if not failed else f"{failed[0]} ({len(failed)} of {len(rows)})"
    means = {k: float(np.mean([r[k] for r in rows])) if all(r[k] is not None for r in rows) else None for k in METRICS}
    seeds = [{k: r[k] for k in ("noise_seed", "status", *METRICS)} for r in rows]
    spread = [r["rms_position_error_m"] for r in rows if r["rms_position_error_m"] is not None]
    sd = float(np.std(spread, ddof=1)) if len(spread) > 1 else None
    return {k: rows[0][k] for k in ("scenario", "trajectory", "model")} | {"status": status, **means, "rms_position_error_m_sd": sd, "seeds": seeds}


def map_errors(true_map: Callable[[np.ndarray, np.ndarray], np.ndarray], maps: dict[str, Callable], theta: np.ndarray,
               pose: np.ndarray, scale: np.ndarray) -> dict:  # fmt: skip
    """How far each map N (object motion → joint motion) is from the hand's, at postures the hand took.

    With N_h the hand's map and P = N_h⁺ (the object motion the hand makes of a joint
    motion in its grasp), a model's N commands the joint motion N Δu for an object motion
    Δu: the hand moves the object by P N Δu, and N Δu − N_h P N Δu is joint motion the
    grasp does not allow, which squeezes or lets go of the object.

    Args:
        true_map: (Θ (n,), u (6,)) ↦ the hand's N_h (n, 6) at its true joint angles.
        maps: name ↦ (Θ (K, n), u (K, 6)) ↦ (K, n, 6), the model's N at the same postures
            (each model applies its own encoder offsets).
        theta: (K, n) the true joint angles [rad]; pose: (K, 6) the object's poses [m, rad].
        scale: (6,) the object motion one unit of each column stands for [m, rad].

    Returns:
        name ↦ {"error": median over the postures of ‖N − N_h‖ / ‖N_h‖, "squeeze": median of
        ‖N − N_h P N‖ / ‖N_h‖} (Frobenius norms, the columns × scale).
    """
    true = np.array([true_map(th, u) for th, u in zip(theta, pose)]) * scale
    inverse = np.linalg.pinv(true)
    size = np.linalg.norm(true, axis=(1, 2))
    out = {}
    for name, model in maps.items():
        N = model(theta, pose) * scale
        moved = inverse @ N
        out[name] = {"error": float(np.median(np.linalg.norm(N - true, axis=(1, 2)) / size)),
                     "squeeze": float(np.median(np.linalg.norm(N - true @ moved, axis=(1, 2)) / size))}  # fmt: skip
    return out


def run_child_cli(args: list[str]) -> None:
    """``cybhand ARGS`` in a child process (training sets its own torch threads), or fail with its error."""
    child = subprocess.run([sys.executable, "-m", "cybhand_drake.cli", *args], capture_output=True, text=True)
    if child.returncode != 0:
        raise RuntimeError(f"cybhand {' '.join(args)} failed: {child.stderr.strip()[-500:]}")


def run(out: Path, curve: list[float], workers: int, reuse: bool = False, duration: float = DURATION,
        trajectories: tuple[str, ...] = tuple(TRAJECTORIES), seed: int = 0, hand: str = DEFAULT_HAND, family: str = HANDS[0],
        learners: tuple[str, ...] = tuple(LEARNERS), noise_seeds: int = 1) -> dict:  # fmt: skip
    """Collect (or, with ``reuse``, take the collect folder a former run left), calibrate and train along the curve, compare.

    Args:
        out: the folder written into (see the module docstring).
        curve: the seconds of exploration each calibration (and network) learns from; the
            longest is collected.
        workers: processes for the comparison runs.
        reuse: take ``out/calibration/collect`` from a former run.
        duration: simulated time of each comparison run [s].
        trajectories: the names of :data:`TRAJECTORIES` compared on.
        seed: the exploration's draw (the scenario's own seed keeps its hand and noise).
        hand: the shipped hand the scenarios are run on.
        family: which of :data:`HANDS` is collected on and compared on.
        learners: which of :data:`LEARNERS` learn from the logs along the curve.
        noise_seeds: how many draws of the sensors' noise each comparison is run at (the
            scenario's seed and those after it; the hand stays the scenario's): its figures
            are their means (:func:`over_seeds`). With the camera lost at 1 s, a run's
            error is set by what the first second's noise left in the estimate: over 8
            seeds the calibrated model's RMS position error on the paper run spread 0.07-0.20 mm.
    """
    from cybhand_drake.learning.from_logs import MINIMUM_S  # (torch: not for the tables alone)

    folder = out / "calibration"
    start = time.perf_counter()
    record = folder / "collect" / "collect.json"
    if reuse and record.is_file():
        collected = json.loads(record.read_text())
    else:
        collected = {"status": collect(_scenario(family, hand), max(curve), seed, folder / "collect", episode=COLLECT_EPISODE_S).status}
    collect_wall = time.perf_counter() - start
    models = {"SDF (nominal)": {}, "network from the model": NETWORK_MODEL}
    curve_rows, calibrations = [], {}
    for seconds in curve:
        start = time.perf_counter()
        calibration = calibrations[seconds] = calibrate(folder / "collect", seconds)
        wall = time.perf_counter() - start
        models[f"calibrated, {seconds:g} s"] = {"calibration": str(calibration.save(folder / f"calibration_{seconds:g}s.yaml"))}
        row = {"seconds": seconds, "frames": calibration.frames, "calibrate_wall_s": wall,
               "residual_rms_m": list(calibration.residual_rms_m)}  # fmt: skip
        for learner in learners if seconds >= MINIMUM_S else ():
            start = time.perf_counter()
            net = folder / f"{learner.replace(' ', '_')}_{seconds:g}s"
            options = [o.format(calibration=models[f"calibrated, {seconds:g} s"]["calibration"]) for o in LEARNERS[learner]]
            learned = row.setdefault("learners", {}).setdefault(learner, {})
            try:
                run_child_cli(["train", "--from-logs", str(folder / "collect"), "--seconds", str(seconds), *options, "--quiet",
                               "--out", str(net)])  # fmt: skip
            except RuntimeError as err:  # too little data for a network: said in the table
                learned["train_error"] = str(err).split("error: ")[-1]
            else:
                learned["forward_map"] = load_checkpoint(net / "network.npz").metadata["patterns"]["forward_map"]
                models[f"{learner}, {seconds:g} s"] = {**NETWORK_MODEL, "checkpoint": str(net / "network.npz")}
            learned["train_wall_s"] = time.perf_counter() - start
        curve_rows.append(row)
    last = calibrations[max(curve)]  # (all of what was collected, unless a longer collect is reused)
    truth = json.loads((folder / "collect" / "truth.json").read_text())
    parameters = {
        "names": list(last.link_names + last.joint_names), "lengths": len(last.link_names),
        "true": truth["link_length_error"] + truth["joint_offset_rad"],
        "identified": list(last.link_length_error + last.joint_offset),
        "sd": list(last.link_length_sd + last.joint_offset_sd),
    }  # fmt: skip
    seeds = [_scenario(family, hand).seed + k for k in range(noise_seeds)]
    tasks = [(s, t, name, changes, duration, hand, family, n) for s in SCENARIOS for t in trajectories for name, changes in models.items()
             for n in seeds]  # fmt: skip
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        runs = list(pool.map(_run, tasks))
    postures = {r["trajectory"]: r.pop("postures") for r in runs if "postures" in r}
    rows = [over_seeds(runs[k : k + len(seeds)]) for k in range(0, len(runs), len(seeds))]
    maps = _maps_against_the_hand(_scenario(family, hand), models, last, truth, folder / "hand_truth.yaml", postures)
    result = {
        "collect": {"seconds": max(curve), "wall_s": collect_wall, "status": collected["status"], "reused": bool(reuse and "environment" in collected)},
        "hand": family, "learners": list(learners), "curve": curve_rows, "runs": rows, "maps": maps, "postures": postures, "duration_s": duration, "trajectories": list(trajectories),
        "noise_seeds": seeds,
        "identified_vs_true": comparison_table(last, folder / "collect"), "parameters": parameters,
        "environment": environment(),
    }  # fmt: skip
    write_json(out / "calibration.json", result)
    write_text(out / "calibration.md", markdown(result))
    save_figure(figure(result), out / "calibration.png")
    return result


def _maps_against_the_hand(config, models: dict, calibration, truth: dict, truth_file: Path, postures: dict) -> dict:
    """:func:`map_errors` of every model with a static map, per trajectory, at the postures of its SDF's-model run.

    The simulated hand's own map is the SDF's with its true link lengths (a calibration of
    the true values, written to ``truth_file``, evaluation only), at its true joint angles,
    onto what its encoders read: with periodic encoder errors e(θ) (the ``unmodelled``
    hand) a joint motion dθ reads as (1 + e'(θ)) dθ. Each model reads the encoders as they
    read: true angles plus the true offsets and e(θ). (A compliant joint's lag, τ/k, moves
    the readings with the torques, not with the posture: the runs see it, the maps do not.)
    """
    from cybhand_drake.config import PatternConfig
    from cybhand_drake.learning.patterns import _Kinematics
    from cybhand_drake.systems.neural import load_mapper_network

    true_offset = np.array(truth["joint_offset_rad"])
    true_lengths = truth["link_length_error"] or [0.0] * len(calibration.link_length_error)  # none drawn: the SDF's
    hand_truth = dataclasses.replace(calibration, link_length_error=tuple(true_lengths), joint_offset=tuple(true_offset),
                                     source="the simulated hand (truth)")  # fmt: skip
    true_kin = _Kinematics(dataclasses.replace(config, calibration=str(hand_truth.save(truth_file))))
    harmonics = draw_encoder_harmonics(config.uncertainty, config.seed, len(true_offset))
    harmonics = np.zeros((len(true_offset), 4)) if harmonics is None else harmonics

    def reading(theta):  # what the encoders read at the true angles θ [rad] (K, n): offset and periodic error
        return theta + true_offset + periodic_error(harmonics, theta)

    def true_map(theta, pose):  # the hand's N_h onto the readings, dr/dθ = 1 + e'(θ)
        return (1 + periodic_error(harmonics, theta, slope=True))[:, None] * true_kin.joint_map(theta, pose)

    def kinematic(file, offset):
        kin = _Kinematics(dataclasses.replace(config, calibration=file))
        return lambda theta, pose: np.array([kin.joint_map(r - offset, u) for r, u in zip(reading(theta), pose)])

    maps = {}
    for name, changes in models.items():
        if "calibration" in changes:
            offset = np.array(load_calibration(changes["calibration"], config.grasp.object, config.grasp.hand).joint_offset)
            maps[name] = kinematic(changes["calibration"], offset)
        elif changes.get("controller") == "neural":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", OutOfDistributionWarning)
                network = load_mapper_network(changes.get("checkpoint"), config.grasp)
            if network.features == "joint":
                maps[name] = lambda theta, pose, network=network: network.joint_maps(reading(theta))
        else:
            maps[name] = kinematic(None, 0.0)
    scale = PatternConfig().range_scale
    return {trajectory: map_errors(true_map, maps, np.array(p["theta"]), np.array(p["pose"]), scale)
            for trajectory, p in postures.items()}  # fmt: skip


def figure(result: dict) -> Figure:
    """Error against seconds of exploration with the camera lost (position, orientation), the maps' error against the
    hand's, and the models' parameter errors."""
    fig = Figure(figsize=(21, 4.6), dpi=120, layout="constrained")
    position, orientation, maps, lengths, offsets = fig.subplots(1, 5, width_ratios=[1, 1, 1, 0.8, 1.1])
    seconds = [row["seconds"] for row in result["curve"]]
    colors = ("tab:blue", "tab:orange", "tab:green")
    for axis, key, scale, label in ((position, "rms_position_error_m", 1e3, "RMS position error [mm]"),
                                    (orientation, "rms_orientation_error_rad", 1e3, "RMS orientation error [mrad]")):  # fmt: skip
        for color, trajectory in zip(colors, result["trajectories"]):
            rows = {r["model"]: r for r in result["runs"] if r["scenario"] == "camera lost at 1 s" and r["trajectory"] == trajectory}
            for model, style in _styles(result):
                runs = [(s, rows[f"{model}, {s:g} s"]) for s in seconds if f"{model}, {s:g} s" in rows]
                kept = [np.nan if r["status"] != "ok" else r[key] * scale for _, r in runs]
                axis.plot([s for s, _ in runs], kept, style, color=color, label=f"{trajectory}: {model}")
                lost = [(s, r[key] * scale) for s, r in runs if r["status"] != "ok" and r[key] is not None]
                if lost:  # a run that dropped the object: its figures up to the drop, crossed
                    axis.plot(*zip(*lost), "x", color=color, ms=9, mew=2)
            axis.axhline(rows["SDF (nominal)"][key] * scale, color=color, ls="--", lw=1, label=f"{trajectory}: SDF's model")
        axis.set(xscale="log", xlabel="seconds of the hand's logs it learned from", ylabel=label)
        _clip(axis, 1.5 * max(r[key] * scale for r in result["runs"] if r["model"] == "SDF (nominal)" and r[key] is not None))
        axis.set_xticks(seconds, [f"{s:g}" for s in seconds])
        axis.minorticks_off()
        axis.grid(alpha=0.3)
    for color, trajectory in zip(colors, result["trajectories"]):
        errors = result["maps"].get(trajectory, {})
        for model, style in _styles(result):
            known = [s for s in seconds if f"{model}, {s:g} s" in errors]
            maps.plot(known, [100 * errors[f"{model}, {s:g} s"]["error"] for s in known], style, color=color)
        if "SDF (nominal)" in errors:
            maps.axhline(100 * errors["SDF (nominal)"]["error"], color=color, ls="--", lw=1)
    maps.set(xscale="log", xlabel="seconds of the hand's logs it learned from", ylabel="map N against the hand's, error [%]")
    _clip(maps, 3.0 * max((100 * m["SDF (nominal)"]["error"] for m in result["maps"].values() if "SDF (nominal)" in m), default=10.0))
    maps.set_xticks(seconds, [f"{s:g}" for s in seconds])
    maps.minorticks_off()
    maps.grid(alpha=0.3)
    maps.set_title("at the postures of the runs (truth)", loc="left")
    position.set_title(f"camera lost at 1 s, {result['duration_s']:g} s runs", loc="left")
    handles, labels = orientation.get_legend_handles_labels()
    handles.append(Line2D([], [], color="0.3", marker="x", ls="none", ms=9, mew=2))
    labels.append("× the object dropped (its figures up to the drop)")
    fig.legend(handles, labels, fontsize=7, loc="outside lower left", ncol=4)
    p = result["parameters"]
    error = np.array(p["identified"]) - np.array(p["true"])
    L = p["lengths"]
    for axis, rows, scale, unit in ((lengths, slice(0, L), 100.0, "link length error [%]"),
                                    (offsets, slice(L, len(p["names"])), 1e3, "encoder offset [mrad]")):  # fmt: skip
        k = np.arange(rows.stop - rows.start)
        axis.errorbar(k, error[rows] * scale, yerr=2 * np.array(p["sd"][rows]) * scale, fmt="o", color="k", capsize=3,
                      label="calibrated: identified − true, ±2σ")  # fmt: skip
        axis.scatter(k, -np.array(p["true"][rows]) * scale, marker="x", color="tab:red", label="the SDF's: 0 − true", zorder=3)
        axis.axhline(0, color="0.5", lw=0.8)
        axis.set_xticks(k, p["names"][rows], rotation=60, fontsize=7)
        axis.set(ylabel=f"{unit}, model − hand")
        axis.grid(alpha=0.3)
    lengths.set_title(f"the model's errors, {max(seconds):g} s of exploration", loc="left")
    lengths.legend(fontsize=7, loc="lower left")
    return fig


def _clip(axis, top: float) -> None:
    """Show 0 to ``top``, and each point above it as an arrow at the top, in its line's colour (a dropped network's error
    would otherwise squash every other curve)."""
    for line in list(axis.get_lines()):
        x, y = (np.asarray(v, float) for v in line.get_data())
        above = y > top
        if above.any():
            axis.plot(x[above], np.full(above.sum(), 0.97 * top), marker=r"$\uparrow$", ls="none", color=line.get_color(), ms=10)
    axis.set_ylim(0, top)


#: The figure's line style of the calibration and of each learner (:data:`LEARNERS`).
STYLES = {"calibrated": "o-", "fine-tuned network": "s:", "hybrid": "^-.", "network from nothing": "d--"}


def _styles(result: dict) -> list[tuple[str, str]]:
    """(model, line style) of the calibration and of the run's learners."""
    return [(model, STYLES[model]) for model in ("calibrated", *result.get("learners", ()))]


def save_figure(fig: Figure, path: Path) -> None:
    """Write a figure as PNG, whole or not at all."""
    with replacing(path) as tmp:
        fig.savefig(tmp, format="png")


def markdown(result: dict) -> str:
    """The tables of a run: the models side by side, per scenario and trajectory."""
    lines = [f"Collected {result['collect']['seconds']:g} s of exploration in {result['collect']['wall_s']:.0f} s; "
             "calibration of the first T seconds:", "", "| T [s] | frames | calibrate [s] | residual RMS per finger [mm] |",
             "|---|---|---|---|"]  # fmt: skip
    for row in result["curve"]:
        residual = ", ".join(f"{1e3 * r:.3f}" for r in row["residual_rms_m"])
        lines.append(f"| {row['seconds']:g} | {row['frames']} | {row['calibrate_wall_s']:.1f} | {residual} |")
    lines += ["", "The networks from the hand, from the same first T seconds (their forward map's residual on held-out "
              "windows, the SDF's model's, and the camera's noise floor, position [mm] / rotation [mrad]):", "",
              "| T [s] | learner | train --from-logs [s] | network | SDF's model | camera floor |", "|---|---|---|---|---|---|"]  # fmt: skip
    for row in result["curve"]:
        for learner, learned in row.get("learners", {}).items():
            if "train_error" in learned:
                lines.append(f"| {row['seconds']:g} | {learner} | {learned['train_wall_s']:.0f} | {learned['train_error']} | | |")
            if "forward_map" in learned:
                f = learned["forward_map"]
                cells = [f"{1e3 * f[k][0]:.3f} / {1e3 * f[k][1]:.2f}" for k in
                         ("held_out_residual_m_rad", "model_held_out_residual_m_rad", "camera_sigma_m_rad")]  # fmt: skip
                lines.append(f"| {row['seconds']:g} | {learner} | {learned['train_wall_s']:.0f} | " + " | ".join(cells) + " |")
    for scenario in SCENARIOS:
        for trajectory in result["trajectories"]:
            lines += ["", f"{scenario}, {trajectory} trajectory, {result['duration_s']:g} s{_over(result)}:", "",
                      "| model | " + " | ".join(label for label, _ in METRICS.values()) + " |",
                      "|---|" + "---|" * len(METRICS)]  # fmt: skip
            for row in result["runs"]:
                if row["scenario"] == scenario and row["trajectory"] == trajectory:
                    cells = [f"{row[k] * scale:.3f}" if row[k] is not None else "–" for k, (_, scale) in METRICS.items()]
                    lines.append(f"| {row['model']}{'' if row['status'] == 'ok' else ' (' + row['status'] + ')'} | " + " | ".join(cells) + " |")
    lines += ["", "Each model's map N against the simulated hand's, at the postures of the SDF's model's runs with the camera "
              "(the truth, for evaluation only; medians; squeeze: the share of N's joint motion the grasp does not allow):",
              "", maps_table(result)]  # fmt: skip
    lines += ["", f"Identified against true (the first {max(r['seconds'] for r in result['curve']):g} s of the exploration):", "",
              result["identified_vs_true"] or ""]  # fmt: skip
    return "\n".join(lines) + "\n"


def _over(result: dict) -> str:
    """What a table's figures are over: ", means over N noise seeds" (nothing for one)."""
    n = len(result.get("noise_seeds", [0]))
    return f", means over {n} noise seeds" if n > 1 else ""


def side_by_side(result: dict, scenario: str) -> str:
    """Markdown: per trajectory, RMS / max position [mm] / RMS orientation [mrad] of the SDF's model, the network from the
    model, and the calibration and each learner from the longest exploration, on one scenario of :data:`SCENARIOS`."""
    longest = f"{result['collect']['seconds']:g} s"
    columns = ["SDF (nominal)", "network from the model", *(f"{m}, {longest}" for m in ("calibrated", *result.get("learners", ())))]
    runs = {(r["trajectory"], r["model"]): r for r in result["runs"] if r["scenario"] == scenario}

    def cell(r) -> str:
        if r is None:
            return "–"
        if r["status"] != "ok":
            return r["status"]
        return " / ".join(f"{r[k] * 1e3:.3f}" if k != "rms_orientation_error_rad" else f"{r[k] * 1e3:.1f}"
                          for k in ("rms_position_error_m", "max_position_error_m", "rms_orientation_error_rad"))  # fmt: skip

    lines = [f"| {scenario}: RMS / max [mm] / orientation [mrad] | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    lines += [f"| {t} | " + " | ".join(cell(runs.get((t, c))) for c in columns) + " |" for t in result["trajectories"]]
    return "\n".join(lines)


def maps_table(result: dict) -> str:
    """Markdown: each model's map against the simulated hand's (:func:`map_errors`), per trajectory, error / squeeze [%]."""
    maps = result["maps"]
    models = list(next(iter(maps.values()), {}))
    lines = ["| map N against the hand's: error / squeeze [%] | " + " | ".join(maps) + " |", "|---|" + "---|" * len(maps)]
    lines += [f"| {m} | " + " | ".join(f"{100 * maps[t][m]['error']:.1f} / {100 * maps[t][m]['squeeze']:.1f}" for t in maps) + " |"
              for m in models]  # fmt: skip
    return "\n".join(lines)


def curve_table(result: dict, scenario: str = "camera lost at 1 s", trajectory: str = "paper") -> str:
    """Markdown: the learning curve, RMS position [mm] (± its sd over the noise seeds) / orientation [mrad] of the calibration and of each learner against
    the seconds of exploration they learned from, beside the SDF's model, on one run. At 0 s the calibration is the SDF's
    model, and a network fine-tuned (or the hybrid's, whose calibration is then the SDF's) the network from the model;
    the network from nothing has none."""
    runs = {r["model"]: r for r in result["runs"] if r["scenario"] == scenario and r["trajectory"] == trajectory}

    def cell(r) -> str:
        if r is None:
            return "–"
        if r["status"] != "ok":
            return r["status"]
        sd = "" if r.get("rms_position_error_m_sd") is None else f" ± {r['rms_position_error_m_sd'] * 1e3:.3f}"
        return f"{r['rms_position_error_m'] * 1e3:.3f}{sd} / {r['rms_orientation_error_rad'] * 1e3:.1f}"

    models = ("calibrated", *result.get("learners", ()))
    lines = ["| seconds of exploration | " + " | ".join(models) + f" | SDF's model ({scenario}, {trajectory}{_over(result)}) |",
             "|---|" + "---|" * (len(models) + 1)]  # fmt: skip
    at_zero = {"calibrated": "SDF (nominal)", "fine-tuned network": "network from the model", "hybrid": "network from the model"}
    lines.append("| 0 s | " + " | ".join(cell(runs.get(at_zero.get(m, ""))) for m in models) + f" | {cell(runs.get('SDF (nominal)'))} |")
    for row in result["curve"]:
        T = f"{row['seconds']:g} s"
        lines.append(f"| {T} | " + " | ".join(cell(runs.get(f"{m}, {T}")) for m in models) + f" | {cell(runs.get('SDF (nominal)'))} |")
    return "\n".join(lines)
