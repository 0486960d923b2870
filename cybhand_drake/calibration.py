"""Kinematic calibration of the hand from its own sensor logs: collect, fit, apply.

1. :func:`collect` runs a scenario's closed loop through random exploration motions
   about the grasp (:class:`~cybhand_drake.systems.trajectory.ExplorationReference`)
   and writes what the hand's sensors gave to ``DIR/sensors.parquet``: the encoder
   readings as the controller read them, every camera frame with the time it was
   taken, the commanded joint torques and the force sensors' contact torques. The
   simulator's truth (the run's whole log, and the hand's true link-length errors and
   encoder offsets) goes to ``DIR/truth.parquet`` and ``DIR/truth.json``, for
   evaluation only: :func:`calibrate` never reads them.
2. :func:`calibrate` identifies each finger's link lengths (as relative errors of the
   SDF's: those :func:`~cybhand_drake.models.link_lengths` counts, the fingertip
   sphere's offset last) and its joints' encoder zero offsets by nonlinear least squares
   (``scipy.optimize.least_squares``). Under the grasp every fingertip sphere touches
   the object, so its centre, where the finger's kinematics put it from the encoder
   readings, lies one tip radius from the object's surface, where the camera saw the
   object at the same instant (the readings interpolated to the frame's time stamp).
   This holds exactly while the fingertips roll on the object, as they do; it
   says nothing of where on the object a fingertip touches, so no contact place is
   a parameter. The residual is that signed distance less the tip radius, per
   finger and frame; the fingers are fitted one by one (they share no parameter).
   A prior of a maker's tolerance (σ = :data:`PRIOR_SD`) keeps the directions the
   motion does not excite near the SDF's values; the uncertainties are the fit's
   covariance, the residuals' spread measured by the fit itself.
3. A scenario's ``calibration: FILE`` puts the identified values into the
   controller: its model plant (and so the mapper, G, κ_h, Eq. 11 and the estimator)
   has the identified link lengths, and the encoder readings have the identified
   offsets taken off (:func:`model_uncertainty`, :func:`encoder_zero`).

The pressing forces' penetration (a few hundredths of a millimetre at this hand's
contact stiffness) and the fingertips' small change of radius under load are left
out of the residual.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from pydrake.math import RigidTransform, RollPitchYaw
from scipy.spatial.transform import Rotation

from cybhand_drake.atomic import replacing, write_json
from cybhand_drake.config import CAMERA_SOURCES, PatternConfig, ScenarioConfig
from cybhand_drake.errors import ConfigError, GraspError, shown
from cybhand_drake.grasp import Grasp, check_reachable
from cybhand_drake.hand import HandModel
from cybhand_drake.kernels import HandParameters
from cybhand_drake.calibration_file import Calibration, encoder_zero, load_calibration, model_uncertainty
from cybhand_drake.models import fingers_included, link_lengths, model_digest

if TYPE_CHECKING:  # for the annotations only (imported where they are used, or they import this module)
    from cybhand_drake.simulation import SimulationResult
    from cybhand_drake.systems.trajectory import ExplorationReference

__all__ = [
    "SENSORS",
    "TRUTH",
    "TRUTH_META",
    "CAMERA_COLUMNS",
    "PRIOR_SD",
    "Calibration",
    "collect",
    "exploration",
    "read_sensors",
    "camera_frames",
    "calibrate",
    "load_calibration",
    "model_uncertainty",
    "encoder_zero",
    "tip_centres",
    "comparison_table",
]

#: What the hand's sensors gave, in a collect folder (one row per control step).
SENSORS = "sensors.parquet"
#: The simulator's truth beside it (evaluation only: no fit reads it).
TRUTH = "truth.parquet"
#: The truth's drawn values (the hand's true link lengths and encoder offsets; evaluation only).
TRUTH_META = "truth.json"
#: The collect's own record: its scenario, seed, episodes and versions.
COLLECT_META = "collect.json"
#: σ of the prior on each link-length error [-] and encoder offset [rad]: a maker's
#: tolerance (lengths within 5 %, encoder zeros within 50 mrad), which holds the
#: directions the data leave open near the SDF's values. Measured on `miscalibrated`
#: (benchmarks/calibration.py): at σ = 0.1 the unexcited directions wander (distal
#: lengths off by up to 8 %) and the camera-lost run is 0.240 mm RMS, at 0.05 it is 0.194 mm.
PRIOR_SD = 0.05
#: The residuals' σ the first fit assumes, before it measures their spread [m].
INITIAL_NOISE = 1e-3
#: Stream of the collect seed the exploration segments are drawn from.
EXPLORATION_STREAM = 7
#: Draws of a segment before an unreachable one is an error.
SEGMENT_TRIES = 50
#: Stream of the scenario's noise seed each later episode's noise seed is drawn from.
EPISODE_NOISE_STREAM = 17
#: Camera frame columns in sensors.parquet: the pose as taken, and when.
CAMERA_COLUMNS = [f"camera_quat_WO_{a} [-]" for a in "wxyz"] + [f"camera_p_WO_{a} [m]" for a in "xyz"] + ["camera_time [s]"]


# -- collect ----------------------------------------------------------------------------
def exploration(
    hand: HandModel, grasp: Grasp, duration: float, seed: int, singular_sigma: float, patterns: PatternConfig | None = None,
    episode: int = 0,
) -> ExplorationReference:  # fmt: skip
    """Random exploration about a grasp for ``duration`` [s], every segment checked reachable on ``hand``.

    Segments are drawn as the training patterns' trajectories (``patterns``' range,
    periods and share of sinusoids; default :class:`~cybhand_drake.config.PatternConfig`)
    from the stream [seed, EXPLORATION_STREAM] (episode 0) or [seed, EXPLORATION_STREAM,
    episode]; one the fingers cannot follow is drawn again.

    Args:
        hand: the hand model the segments are checked on.
        grasp: the grasp at rest that the motions are about.
        duration: the exploration's length [s].
        seed: the seed of the segments' draws.
        singular_sigma: the smallest finger singular value a segment may pass through
            (``grasp.singular_sigma``) [m/rad].
        patterns: the range, periods and share of sinusoids; default ``PatternConfig()``.
        episode: which of a collect's episodes it is (:func:`collect`'s ``episode``).

    Returns:
        an :class:`~cybhand_drake.systems.trajectory.ExplorationReference`.

    Raises:
        GraspError: no reachable segment in SEGMENT_TRIES draws.
    """
    from cybhand_drake.systems.trajectory import ExplorationReference, draw_segment, segment_offset

    patterns = patterns or PatternConfig()
    rng = np.random.default_rng([seed, EXPLORATION_STREAM] + ([episode] if episode else []))
    scale = patterns.range_scale
    rest = np.r_[grasp.X_WO.translation(), RollPitchYaw(grasp.X_WO.rotation()).vector()]
    context = hand.plant.CreateDefaultContext()
    hand.plant.SetPositions(context, grasp.q)
    segments, total = [], 0.0
    while total < duration:
        for _ in range(SEGMENT_TRIES):
            segment = draw_segment(rng, scale, patterns.period_range, patterns.sinusoid_fraction)
            times = np.linspace(0.0, segment["period"], 40)
            offsets = [segment_offset(segment["kind"], segment["amplitude"], segment["period"], t)[0] for t in times]
            poses = [RigidTransform(RollPitchYaw(rest[3:] + d[3:]), rest[:3] + d[:3]) for d in offsets]
            try:
                check_reachable(hand, context, grasp, poses, times, singular_sigma)
            except GraspError:
                continue
            break
        else:
            raise GraspError(f"no reachable exploration segment in {SEGMENT_TRIES} draws (range {patterns.max_translation} m, "
                             f"{patterns.max_rotation} rad)")  # fmt: skip
        segments.append(segment)
        total += segment["period"]
    return ExplorationReference(rest, segments)


def _source(builder, port):
    """The output port that feeds an input port of a system in ``builder``."""
    system, index = builder.connection_map()[(port.get_system(), port.get_index())]
    return system.get_output_port(index)


def collect(
    config: ScenarioConfig, duration: float, seed: int, out: str | Path,
    progress: Callable[[float, float], None] | None = None, patterns: PatternConfig | None = None, episode: float | None = None,
) -> SimulationResult:  # fmt: skip
    """Run the closed loop through exploration motions and write the sensors' logs to ``out``.

    The scenario's own seed keeps its hand and noise; ``seed`` draws the motions. The
    logs are sampled at the control period, when the controller reads its sensors. A
    scenario's ``calibration`` is left out: the readings are the encoders' own, as a
    calibration must see them. The exploration is one run, as long as asked; with
    ``episode``, one longer than that is made of episodes of that length (the last one
    shorter), each a new run from the planned grasp
    with motions of its own (:func:`exploration`'s ``episode``) and sensor noise of its own
    (``noise_seed`` drawn from the scenario's, episode 0 keeping the scenario's): the same
    hand, grasped again. Their logs follow one another in time, each episode's clock
    starting where the last one's ended, with an ``episode`` column; a dropped object ends
    the collect with the episodes so far.

    Writes:
        ``sensors.parquet`` (t [s]; episode; ``q_<joint>_reading [rad]``; the camera's last
        delivered frame, :data:`CAMERA_COLUMNS`; ``tau_<joint>_commanded [N*m]``;
        ``tau_contact_<joint>_reading [N*m]``, the force sensors' contact torques),
        ``truth.parquet`` (the runs' whole logs, :func:`~cybhand_drake.simulation.logs_frame`, with t and episode),
        ``truth.json`` (the hand's link-length errors and encoder offsets) and
        ``collect.json`` (scenario, seeds, status, package versions; per episode its start,
        length, noise seed, segments and status).

    Args:
        config: the scenario (its hand, sensors and noise).
        duration: seconds of exploration [s].
        seed: the seed of the exploration motions.
        out: the output folder.
        progress: optional callable(t_now, t_end) [s], as :func:`~cybhand_drake.simulation.simulate` takes.
        patterns: the motions' range, periods and share of sinusoids; default ``PatternConfig()``.
        episode: the longest run [s] (the hand puts the object down and grasps it again
            after each); None: one run.

    Returns:
        the last episode's :class:`~cybhand_drake.simulation.SimulationResult`.

    Raises:
        ConfigError: the scenario has no encoders or no camera, or ``duration`` is not positive.
        GraspError: the exploration cannot be made reachable.
    """
    from cybhand_drake.simulation import environment

    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ConfigError(f"collect duration must be a positive number of seconds, got {shown(duration)}")
    if episode is not None and not (isinstance(episode, (int, float)) and math.isfinite(episode) and episode > 0):
        raise ConfigError(f"collect episode must be a positive number of seconds, got {shown(episode)}")
    length_s = duration if episode is None else float(episode)
    if config.sensing.object_pose_source not in CAMERA_SOURCES:
        raise ConfigError(f"collecting for a calibration needs a camera: sensing.object_pose_source is "
                          f"{config.sensing.object_pose_source!r}, not one of {sorted(CAMERA_SOURCES)}")  # fmt: skip
    patterns = patterns or PatternConfig()
    count = max(1, math.ceil(duration / length_s - 1e-9))
    noise = np.random.SeedSequence([config.sensor_seed, EPISODE_NOISE_STREAM]).generate_state(count)
    sensors, truths, episodes = [], [], []
    for index in range(count):
        length = min(length_s, duration - index * length_s)
        episode_config = config if index == 0 else dataclasses.replace(config, noise_seed=int(noise[index]))
        start = index * length_s
        ticks = None if progress is None else (lambda now, end, start=start: progress(start + now, duration))
        result, loop, reference, names = _episode(episode_config, length, seed, index, ticks, patterns)
        columns = ["t [s]"] + [f"q_{n}_reading [rad]" for n in names] + CAMERA_COLUMNS
        columns += [f"tau_{n}_commanded [N*m]" for n in names] + [f"tau_contact_{n}_reading [N*m]" for n in names]
        logs = result.logs.copy()
        logs["t [s]"] += start
        logs["camera_time [s]"] += start
        logs.insert(1, "episode", index)
        sensors.append(logs[columns[:1] + ["episode"] + columns[1:]])
        truths.append(logs.drop(columns=columns[1:]))
        episodes.append({"start_s": start, "duration_s": length, "noise_seed": episode_config.sensor_seed,
                         "segments": reference.segments, "status": result.status, "message": result.message})  # fmt: skip
        if result.status != "ok":
            break
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with replacing(out / SENSORS) as tmp:
        pd.concat(sensors, ignore_index=True).to_parquet(tmp, index=False)
    with replacing(out / TRUTH) as tmp:
        pd.concat(truths, ignore_index=True).to_parquet(tmp, index=False)
    write_json(out / TRUTH_META, {"link_length_error": loop.perturbation["link_length_error"],
                                  "joint_offset_rad": loop.perturbation["joint_offset_rad"]})  # fmt: skip
    write_json(out / COLLECT_META, {
        "scenario": dataclasses.replace(config, calibration=None).to_dict(), "exploration_seed": seed,
        "duration_s": float(duration), "episode_s": length_s,
        "exploration_range": {"max_translation_m": patterns.max_translation, "max_rotation_rad": patterns.max_rotation},
        "episodes": episodes, "status": result.status,
        "message": result.message, "model": model_digest(config.grasp.object, config.grasp.hand), "environment": environment(),
    })  # fmt: skip
    return result


def _episode(config: ScenarioConfig, duration: float, seed: int, episode: int, progress, patterns: PatternConfig):
    """One run of a collect from the planned grasp: (its result, loop, exploration, the hand's joint names)."""
    from cybhand_drake.diagram import build_closed_loop, make_hand
    from cybhand_drake.simulation import simulate

    # No error figure is read from the exploration: no start-up to leave out of one (a short collect is not refused).
    config = dataclasses.replace(
        config, calibration=None,
        simulation=dataclasses.replace(config.simulation, duration=float(duration), settle_s=0.0, log_period=config.control_period),
    )  # fmt: skip
    hand, grasp = make_hand(config)
    link_slots(hand)  # (a hand whose link lengths the calibration cannot place is refused before the run)
    reference = exploration(hand, grasp, duration, seed, config.grasp.singular_sigma, patterns, episode)
    loop = build_closed_loop(config, reference=reference, build=False)
    builder, hand = loop.builder, loop.hand
    if not builder.HasSubsystemNamed("encoders"):
        raise ConfigError("collecting for a calibration needs encoders (sensing.joint_angle_noise or uncertainty.joint_offset_error)")
    names = hand.joint_names
    view = builder.GetSubsystemByName("measured_state")
    loop.log_port("encoder_readings", _source(builder, view.get_input_port(0)), [f"q_{n}_reading [rad]" for n in names])
    estimator = builder.GetSubsystemByName("object_filter" if builder.HasSubsystemNamed("object_filter") else "fingertip_pose")
    frame = _source(builder, estimator.GetInputPort("camera_frame"))
    loop.log_port("camera_frames", frame, CAMERA_COLUMNS[:7] + [f"camera_recorded_estimate_{k} [-]" for k in range(7)] + CAMERA_COLUMNS[7:])
    contact = _source(builder, builder.GetSubsystemByName(f"{loop.controller.get_name()}_integral_update").GetInputPort("w_in"))
    loop.log_port("contact_torque_readings", contact, [f"tau_contact_{n}_reading [N*m]" for n in names])
    loop.build()
    return simulate(loop, progress=progress), loop, reference, names


# -- the sensors' logs ------------------------------------------------------------------
def read_sensors(folder) -> tuple[pd.DataFrame, ScenarioConfig, dict]:
    """The sensors' table of a collect folder, its scenario and its record.

    Raises:
        ConfigError: the folder, its sensors.parquet or collect.json is missing,
            unreadable, truncated, or lacks a column.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"collect folder not found: {folder}")
    for name in (SENSORS, COLLECT_META):
        if not (folder / name).is_file():
            raise ConfigError(f"{folder} holds no {name}: make it with `cybhand collect --out {folder}`")
    try:
        record = json.loads((folder / COLLECT_META).read_text(encoding="utf-8"))
        config = ScenarioConfig.from_dict(record["scenario"])
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"{folder / COLLECT_META} is not a collect record: {type(err).__name__}") from None
    try:
        table = pd.read_parquet(folder / SENSORS)
    except Exception as err:  # pyarrow raises several kinds for a damaged file
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"cannot read {folder / SENSORS}: {first[:200]}") from None
    from cybhand_drake.diagram import make_hand

    joints = make_hand(dataclasses.replace(config, calibration=None))[0].joint_names
    needed = ["t [s]"] + [f"q_{n}_reading [rad]" for n in joints] + CAMERA_COLUMNS
    missing = [c for c in needed if c not in table.columns]
    if missing:
        raise ConfigError(f"{folder / SENSORS} lacks {len(missing)} column(s), the first {missing[0]!r}")
    if not np.all(np.isfinite(table[needed].to_numpy(float))):
        raise ConfigError(f"{folder / SENSORS} holds NaN or infinite readings")
    return table, config, record


def camera_frames(table: pd.DataFrame, joints: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each distinct camera frame (taken after the start) with the encoder readings at its time stamp.

    Returns:
        (the times the frames were taken (K,) [s]; readings (K, n) [rad], linearly interpolated between the control samples;
        R_WO (K, 3, 3); p_WO (K, 3) [m]).
    """
    t = table["t [s]"].to_numpy(float)
    stamps = table["camera_time [s]"].to_numpy(float)
    keep = np.r_[True, np.diff(stamps) != 0] & (stamps >= t[0]) & (stamps <= t[-1])
    rows = np.flatnonzero(keep)
    taken = stamps[rows]
    readings = table[[f"q_{n}_reading [rad]" for n in joints]].to_numpy(float)
    theta = np.column_stack([np.interp(taken, t, readings[:, j]) for j in range(readings.shape[1])])
    quat = table[CAMERA_COLUMNS[:4]].to_numpy(float)[rows]
    R = Rotation.from_quat(quat, scalar_first=True).as_matrix()  # normalises each (w, x, y, z)
    return taken, theta, R, table[CAMERA_COLUMNS[4:7]].to_numpy(float)[rows]


# -- the model ----------------------------------------------------------------------------
def tip_centres(
    parameters: HandParameters, finger: int, theta: np.ndarray, errors: np.ndarray | tuple = (), scaled: list[int] | tuple = ()
) -> np.ndarray:
    """Fingertip sphere centres of one finger in W over many postures, with its link lengths scaled.

    The offset of each slot's link in ``scaled`` from the link before it (its body
    origin in the parent, p_PF + R_PF p_MB) is × (1 + its error), the joint moving with
    the link, then the fingertip sphere's offset in the distal link × (1 + the last
    error): what :func:`~cybhand_drake.models.perturbed_models` does to the model, as
    :func:`link_slots` places it.

    Args:
        parameters: the nominal model's :class:`~cybhand_drake.kernels.HandParameters`.
        finger: its index, from 0.
        theta: (N, J) its joint angles in its J slots [rad] (a padding slot's, zero).
        errors: (len(scaled) + 1,) relative length errors [-], or () for none.
        scaled: the slots whose offsets the errors (but the last) scale.

    Returns:
        (N, 3) p_WS [m].
    """
    n, J = theta.shape
    scale = np.ones(J)
    for slot, error in zip(scaled, errors):
        scale[slot] += error
    tip = 1.0 + (errors[-1] if len(errors) else 0.0)
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    p = np.zeros((n, 3))
    for j in range(J):
        X_PF, X_MB = parameters.X_PF[finger, j], parameters.X_MB[finger, j]
        offset = X_PF[:3, 3] + (scale[j] - 1.0) * (X_PF[:3, 3] + X_PF[:3, :3] @ X_MB[:3, 3])
        p = p + R @ offset if j else np.broadcast_to(offset, (n, 3)).copy()
        R = (R @ X_PF[:3, :3]) if j else np.broadcast_to(X_PF[:3, :3], (n, 3, 3))
        R = R @ Rotation.from_rotvec(np.outer(theta[:, j], parameters.axis[finger, j])).as_matrix()  # Drake's revolute joint
        p = p + R @ X_MB[:3, 3]
        R = R @ X_MB[:3, :3]
    return p + R @ (parameters.p_TipS[finger] * tip)


def link_slots(hand: HandModel) -> list[list[int]]:
    """Per finger, the joint slots whose offsets in the link before its link-length errors scale (its sphere's last).

    The rule of :func:`~cybhand_drake.models.perturbed_models` in the kernels' terms:
    fingers that are included models scale the distal joint's offset (the proximal
    link); a one-file model, every non-zero offset of a joint along the chain after the
    first.

    Raises:
        ConfigError: the hand's link lengths do not sit on its joints' offsets (a
            fingertip link welded below a finger's last joint has one of its own).
    """
    parameters = hand.parameters
    if fingers_included(hand.description):
        slots = [[hand.J - 1] for _ in range(hand.F)]
    else:
        X_PF, X_MB = parameters.X_PF, parameters.X_MB
        slots = [[j for j in range(hand.J - count + 1, hand.J)
                  if np.linalg.norm(X_PF[i, j, :3, 3] + X_PF[i, j, :3, :3] @ X_MB[i, j, :3, 3]) > 1e-9]
                 for i, count in enumerate(hand.joint_counts)]  # fmt: skip
    placed, counted = sum(len(s) + 1 for s in slots), link_lengths(hand.description)
    if placed != counted:
        raise ConfigError(f"the calibration cannot place the link lengths of hand {hand.description.name!r} on its joints: "
                          f"the model has {counted}, its joints' offsets {placed} (a link welded inside a finger's chain, "
                          "such as a fingertip link below its last joint, has a length of its own)")  # fmt: skip
    return slots


def parameter_names(hand: HandModel) -> tuple[list[str], list[str]]:
    """The names of a calibration's link-length errors and encoder offsets, in its order, for the tables."""
    links = []
    for finger, slots, cols in zip(hand.fingers, link_slots(hand), hand.finger_joints):
        names = hand.joint_names[cols]
        first = hand.J - len(names)
        links += [f"link to {names[slot - first]}" for slot in slots] + [f"{finger} fingertip"]
    return links, list(hand.joint_names)


def _signed_distance(points: np.ndarray, box: bool, half_size: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of points (N, 3) in the object's frame from its surface [m]."""
    if not box:
        return np.linalg.norm(points, axis=1) - half_size[0]
    q = np.abs(points) - half_size
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


# -- calibration --------------------------------------------------------------------------
def calibrate(folder, seconds: float | None = None) -> Calibration:
    """Identify the hand's link lengths and encoder offsets from a collect folder's sensors (module docstring).

    Args:
        seconds: use only the first ``seconds`` of the logs (a learning curve); default: all.

    Raises:
        ConfigError: the folder's data are missing, malformed, or too few (fewer than 50 camera frames).
    """
    from scipy.optimize import least_squares

    from cybhand_drake.diagram import make_hand

    table, config, _ = read_sensors(folder)
    if seconds is not None:
        table = table[table["t [s]"] <= seconds]
    hand = make_hand(dataclasses.replace(config, calibration=None))[0]
    parameters, geometry = hand.parameters, hand.geometry
    slots = link_slots(hand)
    _, theta, R_WO, p_WO = camera_frames(table, hand.joint_names)
    if len(theta) < 50:
        raise ConfigError(f"{Path(folder) / SENSORS} holds {len(theta)} camera frames; a calibration needs at least 50")
    padded = np.array([hand.padded(row) for row in theta])  # (K, F J): the readings in the joint slots
    errors, offsets, error_sd, offset_sd, residuals, nominal = [], [], [], [], [], []
    for i, (scaled, count) in enumerate(zip(slots, hand.joint_counts)):
        angles = padded[:, hand.J * i : hand.J * i + hand.J]
        links, real = len(scaled) + 1, slice(hand.J - count, hand.J)

        def residual(x, sigma, angles=angles, i=i, scaled=scaled, links=links, real=real):
            shifted = angles.copy()
            shifted[:, real] -= x[links:]
            p_WS = tip_centres(parameters, i, shifted, x[:links], scaled)
            p_OS = np.einsum("kji,kj->ki", R_WO, p_WS - p_WO)
            gaps = _signed_distance(p_OS, parameters.box, parameters.half_size) - geometry.tip_radius
            return np.r_[gaps / sigma, x / PRIOR_SD]

        # The data's noise is not known before the fit: fit at a guess, then at the
        # residuals' own spread, from there.
        x, sigma = np.zeros(links + count), INITIAL_NOISE
        nominal.append(float(np.sqrt(np.mean((residual(x, 1.0)[: len(angles)]) ** 2))))
        for _ in range(2):
            fit = least_squares(residual, x, args=(sigma,), x_scale=PRIOR_SD, method="lm")
            x = fit.x
            sigma = float(np.sqrt(np.mean((fit.fun[: len(angles)] * sigma) ** 2)))
        fit = least_squares(residual, x, args=(sigma,), x_scale=PRIOR_SD, method="lm")
        sd = np.sqrt(np.diag(np.linalg.inv(fit.jac.T @ fit.jac)))
        errors += list(fit.x[:links])
        error_sd += list(sd[:links])
        offsets += list(fit.x[links:])
        offset_sd += list(sd[links:])
        residuals.append(float(np.sqrt(np.mean((fit.fun[: len(angles)] * sigma) ** 2))))
    link_names, joint_names = parameter_names(hand)
    return Calibration(
        link_length_error=tuple(float(v) for v in errors), link_length_sd=tuple(float(v) for v in error_sd),
        joint_offset=tuple(float(v) for v in offsets), joint_offset_sd=tuple(float(v) for v in offset_sd),
        residual_rms_m=tuple(residuals), nominal_residual_rms_m=tuple(nominal), link_names=tuple(link_names),
        joint_names=tuple(joint_names), frames=len(theta), model=model_digest(config.grasp.object, config.grasp.hand),
        object=config.grasp.object, source=str(Path(folder).resolve()),
    )  # fmt: skip


def comparison_table(calibration: Calibration, folder) -> str | None:
    """A Markdown table of identified against true values, when the collect folder has its truth file; else None."""
    path = Path(folder) / TRUTH_META
    if not path.is_file():
        return None
    truth = json.loads(path.read_text(encoding="utf-8"))
    lines = ["| parameter | true | identified | ± sd | error |", "|---|---|---|---|---|"]
    true_errors = truth["link_length_error"] or [0.0] * len(calibration.link_length_error)  # none drawn: the SDF's
    for name, true, got, sd in zip(calibration.link_names, true_errors, calibration.link_length_error, calibration.link_length_sd):
        lines.append(f"| {name} length error [%] | {100 * true:+.2f} | {100 * got:+.2f} | {100 * sd:.2f} | {100 * (got - true):+.2f} |")
    for name, true, got, sd in zip(calibration.joint_names, truth["joint_offset_rad"], calibration.joint_offset, calibration.joint_offset_sd):
        lines.append(f"| {name} offset [mrad] | {1e3 * true:+.2f} | {1e3 * got:+.2f} | {1e3 * sd:.2f} | {1e3 * (got - true):+.2f} |")
    return "\n".join(lines)
