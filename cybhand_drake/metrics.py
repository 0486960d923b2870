"""A run's figures of merit from its logs: what each is (:data:`METRICS`), and how they are computed.

Errors count from ``settle_s`` on; contact, friction and slip figures over the whole run
or after settling as each says. A figure that cannot be had is None, and
``null_reason`` says why (:func:`compute_metrics`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from cybhand_drake.diagram import ClosedLoop
from cybhand_drake.hand import quaternion_to_rotation, tip_spheres
from cybhand_drake.hands import finger_chains

__all__ = ["CONTACT_THRESHOLD", "METRICS", "NEES_BAND", "compute_metrics", "declared", "estimate_metrics", "friction_ratio_drift",
           "rms", "saturated_fraction", "settled_errors"]


#: A fingertip pressing with less than this counts as out of contact [N].
CONTACT_THRESHOLD = 1e-3

#: Every key of a run's metrics (:attr:`SimulationResult.metrics`, metrics.json) → what it
#: is, with its unit, in the order a run writes them. A key marked "only ..." is there
#: only then; every other key is in every run's metrics. A figure that cannot be had
#: (NaN or infinite, or a run that ended before ``settle_s``) is None (JSON null), and
#: ``null_reason`` says why. :func:`simulate` refuses to return a key not declared here.
METRICS = {
    "status": 'how the run ended: "ok", "object_dropped", "simulation_failed" or "interrupted"',
    "rms_position_error_m": "RMS of the object's position error ‖p_WO,d − p_WO‖ from settle_s on [m]",
    "max_position_error_m": "largest position error from settle_s on [m]",
    "rms_orientation_error_rad": "RMS of the object's orientation error (the angle of the rotation from the desired orientation to the true one) from settle_s on [rad]",
    "max_orientation_error_rad": "largest orientation error from settle_s on [rad]",
    "min_active_contacts": "fewest fingertips pressing on the object (normal force above 1 mN) at a log sample, over the whole run [-]",
    "max_friction_ratio": "largest tangential / (μ · normal) force of a pressing fingertip over the whole run; 1 is the edge of the friction cone [-]",
    "max_joint_torque_Nm": "largest magnitude of an applied joint torque over the whole run [N m]",
    "rms_internal_force_error_n": "RMS of ‖P_η φ − φ_cd‖, the fingertip forces' internal part against the commanded squeeze, from settle_s on [N]",
    "max_slip_m": "largest distance a fingertip's contact point slid over the object (∫ slip speed dt, per finger) [m]",
    "contact_slip_m": "largest distance a fingertip's contact point slid over the object from settle_s on: ∫ slip speed dt, per finger, the slip speed being the contact's tangential relative velocity (rolling is not sliding) [m]",
    "contact_walk_m": "largest distance between where a fingertip touched the object (in the object's frame) at settle_s and at the end: the grasp's net walk, where contact_slip_m also counts sliding back and forth [m]",
    "friction_ratio_drift": "mean friction ratio of the pressing fingertips over the last 10 % of the time from settle_s on, over that of the first 10 %: above 1 while the grasp creeps towards its friction cones [-]",
    "min_finger_sigma_m_per_rad": "smallest singular value of a finger's contact-point Jacobian κ_i (the blocks of κ_h the mappers invert) at a log sample, over the whole run: how near a finger came to a singular posture [m/rad]",
    "settle_s": "start-up time left out of the error figures (simulation.settle_s) [s]",
    "sim_time_s": "simulated time reached (less than the duration when the run stopped early) [s]",
    "wall_time_s": "wall-clock time of the simulation loop [s]",
    "real_time_factor": "simulated time / wall-clock time [-]",
    "pose_estimate_rms_error_m": "RMS distance of the object position the controller read from the true one, from settle_s on, whatever the pose source [m]",
    "estimate_consistency": "share of the samples from settle_s on whose pose NEES lies in the χ² 95 % band of 6 degrees of freedom (only with sensing.object_pose_source: filter) [-]",
    "identified_object_mass_kg": "the object's mass the filter identified, at the end of the run (only with the filter) [kg]",
    "identified_object_mass_sd_kg": "standard deviation of that mass estimate (only with the filter) [kg]",
    "identified_object_com_m": "the object's centre of mass the filter identified, [x, y, z] in its frame O, at the end of the run (only with the filter) [m]",
    "null_reason": "why a figure is None (only when one is)",
    "saturated_fraction": "share of the logged samples with a commanded joint torque at its limit (the actuation's torque_limit or the SDF's effort) [-]",
    "message": "why the run stopped, one line naming the time and the cause (only when status is not \"ok\")",
}

def declared(metrics: dict) -> dict:
    """The metrics in :data:`METRICS`' order.

    Raises:
        RuntimeError: a key that :data:`METRICS` does not declare (a metric added
            without its description).
    """
    undeclared = sorted(set(metrics) - set(METRICS))
    if undeclared:
        raise RuntimeError(f"metrics {undeclared} are not declared in cybhand_drake.metrics.METRICS")
    return {key: metrics[key] for key in METRICS if key in metrics}

def settled_errors(logs: pd.DataFrame, settle_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The object's pose errors from ``settle_s`` [s] on, leaving out the start-up transient.

    Returns:
        (position, orientation): (n,) position error norm [m] and orientation error
        angle [rad] of the n log samples with t ≥ settle_s.
    """
    after = logs["t [s]"].to_numpy() >= settle_s
    return logs["position_error [m]"].to_numpy()[after], logs["orientation_error [rad]"].to_numpy()[after]


def rms(values: np.ndarray) -> float:
    """Root mean square of an array (NaN for an empty one)."""
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else float("nan")


def compute_metrics(logs: pd.DataFrame, loop: ClosedLoop, wall_time: float, status: str) -> dict:
    """Figures of merit of a run.

    Errors count from ``settle_s`` on (the start-up transient is left out); contact
    and friction figures count over the whole run. A figure that would be NaN or
    infinite (the logs of a failed run) is None, and ``null_reason`` says why, so
    the dict is strict JSON.

    Returns:
        the keys of :data:`METRICS` from ``status`` to ``real_time_factor``, those of
        :func:`estimate_metrics`, and ``null_reason`` when a figure is None.
    """
    settle = loop.config.simulation.settle_s
    t = logs["t [s]"].to_numpy()
    position, orientation = settled_errors(logs, settle)
    normal = logs[[c for c in logs.columns if c.endswith("_normal [N]")]].to_numpy()
    ratio = logs[[c for c in logs.columns if c.startswith("friction_ratio_")]].to_numpy()
    torque = logs[[c for c in logs.columns if c.startswith("tau_") and "commanded" not in c]].to_numpy()
    sim_time = float(t[-1]) if len(t) else 0.0

    def stat(f, values):
        return float(f(values)) if len(values) else None

    metrics = {
        "status": status,
        "rms_position_error_m": stat(rms, position),
        "max_position_error_m": stat(np.max, position),
        "rms_orientation_error_rad": stat(rms, orientation),
        "max_orientation_error_rad": stat(np.max, orientation),
        "min_active_contacts": int(np.min(np.sum(normal > CONTACT_THRESHOLD, axis=1))) if len(t) else 0,
        "max_friction_ratio": float(np.nanmax(ratio)) if np.any(np.isfinite(ratio)) else None,
        "max_joint_torque_Nm": float(np.max(np.abs(torque))) if len(t) else None,
        "rms_internal_force_error_n": stat(rms, logs["internal_force_error [N]"].to_numpy()[t >= settle]),
        "max_slip_m": _largest_slip(logs),
        "contact_slip_m": _largest_slip(logs[logs["t [s]"] >= settle]),
        "contact_walk_m": contact_walk(loop, logs, settle),
        "friction_ratio_drift": friction_ratio_drift(t, ratio, settle),
        "min_finger_sigma_m_per_rad": stat(np.min, logs[[c for c in logs.columns if c.startswith("sigma_min_")]].to_numpy().ravel()),
        "settle_s": settle,
        "sim_time_s": sim_time,
        "wall_time_s": wall_time,
        "real_time_factor": sim_time / wall_time if wall_time > 0 else None,
    }
    metrics.update(estimate_metrics(logs, settle))
    reasons = []
    if not len(position):
        reasons.append(f"the position and orientation errors, contact_slip_m and friction_ratio_drift: the run ended before settle_s = {settle:g} s")
    elif metrics["friction_ratio_drift"] is None:
        reasons.append("friction_ratio_drift: no fingertip pressed in the first or the last tenth of the time from settle_s on")
    nonfinite = [k for k, v in metrics.items() if isinstance(v, float) and not np.isfinite(v)]
    if nonfinite:
        for k in nonfinite:
            metrics[k] = None
        signals = logs.drop(columns=[c for c in logs.columns if c.startswith("friction_ratio_")]).to_numpy()
        rows = np.flatnonzero(~np.all(np.isfinite(signals), axis=1))
        since = f" from t = {t[rows[0]]:.3f} s" if len(rows) else ""
        reasons.append(f"{', '.join(nonfinite)}: not finite, the logs hold NaN or infinite values{since}")
    if reasons:
        metrics["null_reason"] = "; ".join(reasons)
    return metrics


#: The two-sided 95 % band of a χ² variable of 6 degrees of freedom (the pose's NEES).
NEES_BAND = tuple(float(v) for v in stats.chi2.ppf([0.025, 0.975], 6))


def estimate_metrics(logs: pd.DataFrame, settle_s: float) -> dict:
    """How well the controller's picture of the object matched it, from ``settle_s`` [s] on.

    Each log sample holds the estimate the controller last read and the true pose at
    that instant (:func:`~cybhand_drake.diagram.add_loggers`).

    Returns:
        ``pose_estimate_rms_error_m`` (the estimated position against the true one,
        whatever the pose source); with the object-state filter also
        ``estimate_consistency`` (the share of those samples whose pose NEES lies in
        the χ² 95 % band of 6 degrees of freedom, :data:`NEES_BAND`), and the load it
        identified at the end: ``identified_object_mass_kg``, its standard deviation
        ``identified_object_mass_sd_kg``, ``identified_object_com_m`` (in O, m).
    """
    settled = logs["t [s]"].to_numpy() >= settle_s
    metrics = {"pose_estimate_rms_error_m": rms(logs["pose_estimate_error [m]"].to_numpy()[settled]) if settled.any() else None}
    if "pose_estimate_nees [-]" in logs and len(logs):
        nees = logs["pose_estimate_nees [-]"].to_numpy()[settled]
        lo, hi = NEES_BAND
        metrics["estimate_consistency"] = float(np.mean((nees > lo) & (nees < hi))) if len(nees) else None
        last = logs.iloc[-1]
        metrics["identified_object_mass_kg"] = float(last["object_mass_identified [kg]"])
        metrics["identified_object_mass_sd_kg"] = float(last["object_mass_identified_sd [kg]"])
        com = [float(last[f"object_com_{axis}_identified [m]"]) for axis in "xyz"]
        metrics["identified_object_com_m"] = com if np.all(np.isfinite(com)) else None
    return metrics


def friction_ratio_drift(t: np.ndarray, ratio: np.ndarray, settle: float) -> float | None:
    """Mean friction ratio over the last 10 % of [settle, t_end] over that of its first 10 % (None when either is undefined).

    Args:
        t: (m,) sample times [s]; ratio: (m, F) friction ratios, NaN where a fingertip does not press.
    """
    if len(t) == 0 or t[-1] <= settle:
        return None
    tenth = 0.1 * (t[-1] - settle)
    first = ratio[(t >= settle) & (t <= settle + tenth)]
    last = ratio[t >= t[-1] - tenth]
    if not (np.any(np.isfinite(first)) and np.any(np.isfinite(last))):
        return None
    before = float(np.nanmean(first))
    return float(np.nanmean(last)) / before if before > 0 else None


def _largest_slip(logs: pd.DataFrame) -> float | None:
    """The largest distance a fingertip's contact point slid over the object [m]: ∫ slip speed dt, per finger."""
    t = logs["t [s]"].to_numpy()
    if len(t) < 2:
        return None
    speed = logs[[c for c in logs.columns if c.startswith("slip_speed_")]].to_numpy()
    return float(np.max(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)[:, None], axis=0)))


def contact_walk(loop: ClosedLoop, logs: pd.DataFrame, settle: float) -> float | None:
    """The largest distance between a fingertip's contact point on the object at ``settle`` and at the end, in O [m].

    Each contact point is the object surface's point nearest the fingertip sphere's
    centre, placed by the simulated plant's own kinematics (its link lengths, not the
    controller's) at the logged true state. None: the run ended before ``settle``.
    """
    t = logs["t [s]"].to_numpy()
    after = np.flatnonzero(t >= settle)
    if len(after) < 2:
        return None
    plant, hand = loop.plant, loop.hand
    context = plant.CreateDefaultContext()
    distal = [chain[-1].child_body() for chain in finger_chains(plant, hand.description)]
    centres = [centre for _, centre, _ in tip_spheres(plant, loop.scene_graph, hand.description)]
    quaternion = [f"quat_WO_{a} [-]" for a in "wxyz"]
    position = [f"p_WO_{a} [m]" for a in "xyz"]
    places = []
    for row in (after[0], after[-1]):
        sample = logs.iloc[row]
        q = np.r_[[sample[f"q_{name} [rad]"] for name in hand.joint_names], sample[quaternion].to_numpy(float), sample[position].to_numpy(float)]
        plant.SetPositions(context, q)
        R_WO = quaternion_to_rotation(q[hand.n : hand.n + 4])
        p_WS = np.array([plant.CalcPointsPositions(context, body.body_frame(), centre.reshape(3, 1), plant.world_frame())[:, 0]
                         for body, centre in zip(distal, centres)])  # fmt: skip
        places.append(hand.geometry.surface_point((p_WS - q[hand.n + 4 :]) @ R_WO)[0])
    return float(np.max(np.linalg.norm(places[1] - places[0], axis=1)))


def saturated_fraction(loop: ClosedLoop, logs: pd.DataFrame) -> float | None:
    """Share of the logged samples with a commanded joint torque at its limit (the actuation's or the SDF's effort).

    The commanded torque is logged every log period, a sample of the control updates
    (every one of them at the default 5 ms log and 1 ms control periods would keep
    12 numbers per millisecond in memory).
    """
    commanded = np.abs(logs[[c for c in logs.columns if c.endswith("_commanded [N*m]")]].to_numpy())
    if len(commanded) == 0:
        return None
    plant = loop.plant
    effort = np.full(plant.num_velocities(), np.inf)  # per joint (an unlimited actuator's is inf)
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        effort[actuator.joint().velocity_start()] = actuator.effort_limit()
    limit = effort[loop.hand.hand_v]  # in the hand's order
    if loop.config.actuation.torque_limit is not None:
        limit = np.minimum(limit, loop.config.actuation.torque_limit)
    return float(np.mean(np.any(commanded >= limit * (1 - 1e-9), axis=1)))
