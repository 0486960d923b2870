"""What the realistic hand's tracking error is made of: the shipped scenario with one imperfection taken away at a time.

Runs the shipped ``realistic`` scenario (seed 0, the paper's trajectory, its duration)
as shipped, held still, and with one part of the hand made ideal in each further row
(its kinematic errors, its object's errors, the force sensors' noise, half the
camera's noise, the camera's latency, the motors' lag and limit, the command delay; last, the controller's
internal-force integral switched off, to see which path the force noise takes), and prints a Markdown
table of the tracking error (true pose against the reference) beside the estimate's
error, after ``settle_s``. The controller is the shipped one in every row, its
filter's covariances following the scenario as always, so a row says what that
imperfection costs the loop as it is. A last row is no run but a bound
(:func:`offset_bound`): how well any estimator can know the kinematic offset that only
the camera sees.

    python benchmarks/error_budget.py [--json bench-results/error_budget.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from cybhand_drake.diagram import build_closed_loop, make_hand
from cybhand_drake.estimation import ERROR_SIZE, MEMORY
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.simulation import simulate
from cybhand_drake.systems.object_filter import filter_settings

from common import mm, save_json

#: (row label, {section: changes}) from the shipped scenario; "trajectory" changes the reference.
CASES = (
    ("as shipped", {}),
    ("held still", {"trajectory": {"amplitude": (0.0,) * 6}}),
    ("no kinematic errors (links, encoder zeros)", {"uncertainty": {"link_length_error": 0.0, "joint_offset_error": 0.0}}),
    ("the model's object (mass, inertia, centre of mass, friction)",
     {"uncertainty": {"object_mass_scale": 1.0, "object_inertia_scale": 1.0, "object_com_offset": (0.0, 0.0, 0.0), "friction_scale": 1.0}}),
    ("no force-sensor noise", {"sensing": {"force_noise": 0.0}}),
    ("half the camera's noise", {"sensing": {"camera_position_noise": 0.00025, "camera_orientation_noise": 0.005}}),
    ("no camera latency", {"sensing": {"camera_latency_s": 0.0}}),
    ("ideal motors (no lag, no torque limit but the SDF's)", {"actuation": {"bandwidth_hz": 0.0, "torque_limit": None}}),
    ("no command delay", {"actuation": {"delay_steps": 0}}),
    ("(the controller's internal-force integral off, Z_i = 0)", {"gains": {"force_integral_gain": 0.0}}),
)  # fmt: skip


def run(case) -> dict:
    label, changes = case
    config = resolve_scenario("realistic")
    for section, values in changes.items():
        config = dataclasses.replace(config, **{section: dataclasses.replace(getattr(config, section), **values)})
    m = simulate(build_closed_loop(config)).metrics
    row = {"case": label, **{k: m.get(k) for k in ("status", "rms_position_error_m", "max_position_error_m",
           "rms_orientation_error_rad", "pose_estimate_rms_error_m", "estimate_consistency")}}  # fmt: skip
    print(json.dumps(row), flush=True)
    return row


def offset_bound(config) -> float:
    """The RMS over the scored window (settle_s to the end) of the kinematic offset's position error that the camera alone leaves [m].

    The hand's kinematic errors put its fingertips' view of the object off by an offset
    b_p whose prior σ₀ (per axis) the filter derives from the scenario's link and
    encoder errors; only the camera, σ_p at f frames a second, sees it. Held still it is
    constant, so no estimator knows it better at time t than the information bound
    σ(t)² = 1 / (1/σ₀² + f t / σ_p²) per axis; whatever remains of it is in the pose
    the controller holds at the reference. Its mean over [t₀, t₁] is, per axis with
    a = 1/σ₀² and b = f/σ_p², ln((a + b t₁)/(a + b t₀)) / (b (t₁ − t₀)).
    """
    hand, grasp = make_hand(config)
    prior = filter_settings(config, hand, grasp).memory[MEMORY["covariance"]].reshape(ERROR_SIZE, ERROR_SIZE)
    a = 1.0 / np.diag(prior)[15:18]
    b = config.sensing.camera_rate_hz / config.sensing.camera_position_noise**2
    t0, t1 = config.simulation.settle_s, config.simulation.duration
    return float(np.sqrt(np.sum(np.log((a + b * t1) / (a + b * t0)) / (b * (t1 - t0)))))


def table(rows) -> str:
    lines = ["| taken away | status | tracking RMS | max | estimate RMS | orientation RMS | consistency |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] == "bound":
            lines.append(f"| {r['case']} | – | – | – | {mm(r['pose_estimate_rms_error_m'])} | – | – |")
            continue
        orientation = "–" if r["rms_orientation_error_rad"] is None else f"{r['rms_orientation_error_rad'] * 1e3:.1f} mrad"
        consistency = "–" if r["estimate_consistency"] is None else f"{r['estimate_consistency']:.2f}"
        lines.append(f"| {r['case']} | {r['status']} | {mm(r['rms_position_error_m'])} | {mm(r['max_position_error_m'])} | "
                     f"{mm(r['pose_estimate_rms_error_m'])} | {orientation} | {consistency} |")  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default="bench-results/error_budget.json")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run, CASES))
    rows.append({"case": "(bound: what the camera alone can tell of the kinematic offset held still, any estimator)", "status": "bound",
                 "pose_estimate_rms_error_m": offset_bound(resolve_scenario("realistic"))})  # fmt: skip
    save_json(args.json, rows)
    print(table(rows))


if __name__ == "__main__":
    main()
