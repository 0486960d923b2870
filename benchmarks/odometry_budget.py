"""What limits the models learned from the logs with the camera lost: the unmodelled hand with one of its encoders' imperfections taken away at a time.

Takes the learning study's models at its longest point (``--study``: the folder that
``benchmarks/calibration.py --scenario unmodelled`` wrote, its calibration and its
networks of :data:`SECONDS` of logs) and runs each on ``unmodelled_occluded`` (the camera
lost from 1 s on), on the study's three trajectories at its noise seeds, 10 s each:
as the study ran them, and with one part of what the encoders read made ideal in each
further row. The models stay as learned, so a row says what that imperfection costs
each of them as it is:

- no periodic errors (``uncertainty.encoder_harmonic_error`` 0);
- rigid joints (``uncertainty.joint_compliance`` 0);
- (networks only) the first reading without its noise: the joints' odometry
  (:class:`~cybhand_drake.systems.odometry.JointOdometry`) latches the encoders' first
  reading less that reading's noise sample (its rounding to the encoder's step stays),
  every later reading as the hand gives it;
- (networks only) every reading of the odometry less its noise sample;
- (networks only) the true joint angles: the odometry reads the plant's joint angles plus
  the encoders' zero offsets (no noise, periodic error, lag or rounding).

In every row the controller and the filter's other inputs read the encoders as the
scenario has them. The noise is taken from what the odometry reads, not from the
scenario: the filter takes the joints' pose's covariance from the scenario's σ, and with
σ = 0 it trusted the joints' pose alone (in a run of this benchmark with such a row, not
kept: every model 2–7× worse). The last three rows are
measurement devices, not options of the loop: they replace, in this run only,
:func:`cybhand_drake.systems.sensing.add_joint_odometry` by one wired so.

    python benchmarks/odometry_budget.py --study bench-results/docs/learning_unmodelled [--json bench-results/odometry_budget.json] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import Adder, ConstantVectorSource

from cybhand_drake.analysis.calibration import NETWORK_MODEL, _run
from cybhand_drake.calibration_file import encoder_zero
from cybhand_drake.hands import DEFAULT_HAND
from cybhand_drake.simulation import environment
from cybhand_drake.systems import sensing
from cybhand_drake.systems.neural import load_mapper_network
from cybhand_drake.systems.odometry import JointOdometry

from common import mm, save_json

#: The study's scenario compared on (of :data:`~cybhand_drake.analysis.calibration.SCENARIOS`): the camera lost from 1 s on.
OCCLUDED = "camera lost at 1 s"
#: Seconds of logs of the study's models compared (its longest point).
SECONDS = 600
#: (row label, {section: changes} of the scenario, what the networks' odometry reads: "encoders", "first reading without noise",
#: "readings without noise", "true angles").
CASES = (
    ("as learned", {}, "encoders"),
    ("no periodic errors", {"uncertainty": {"encoder_harmonic_error": 0.0}}, "encoders"),
    ("rigid joints", {"uncertainty": {"joint_compliance": 0.0}}, "encoders"),
    ("the odometry's first reading without its noise", {}, "first reading without noise"),
    ("the odometry's readings without their noise", {}, "readings without noise"),
    ("the odometry on the true joint angles", {}, "true angles"),
)
#: The study's models compared: label → its file in the study's ``calibration/`` folder.
MODELS = {"calibrated": f"calibration_{SECONDS}s.yaml", "hybrid": f"hybrid_{SECONDS}s/network.npz",
          "fine-tuned network": f"fine-tuned_network_{SECONDS}s/network.npz"}  # fmt: skip


class _LessNoise(LeafSystem):
    """The encoders' readings (n) [rad] less the noise samples they carry: ``first`` only at t = 0, else at every time.

    Args:
        n: the joints.
        sigma: the encoders' noise σ [rad].
        seed: the scenario's sensor seed (the encoders' noise stream is drawn from it).
        period: the noise's sample period, the control period [s].
        first: take the noise off the first reading only.
    """

    def __init__(self, n: int, sigma: float, seed: int, period: float, first: bool):
        super().__init__()
        self._stream = sensing.NoiseStream(n, seed, sensing.NOISE_STREAMS["encoder_noise"])  # the encoders' own stream
        self._sigma, self._period, self._first = sigma, period, first
        self._in = self.DeclareVectorInputPort("readings", n)
        self.DeclareVectorOutputPort("readings", n, self._calc, {self._in.ticket(), self.time_ticket()})

    def _calc(self, context, output) -> None:
        t = context.get_time()
        noise = 0.0 if self._first and t > 0.5 * self._period else self._sigma * self._stream.at(t, self._period)
        output.SetFromVector(self._in.Eval(context) - noise)


def _odometry_reading(reads: str):
    """An ``add_joint_odometry`` whose odometry reads ``reads`` (:data:`CASES`), in the signature of the loop's own."""

    def add(builder, config, hand, angles, estimator):
        network = load_mapper_network(config.checkpoint, config.grasp)
        if reads == "true angles":
            plant = next(s for s in builder.GetSystems() if isinstance(s, MultibodyPlant))
            true = sensing.select_rows(builder, "true_joint_angles_for_odometry", plant.get_state_output_port(), hand.hand_q)
            offsets = sensing.draw_joint_offsets(config.uncertainty, config.seed, hand.n) - encoder_zero(config, hand.n)  # as the encoders read
            zero = builder.AddSystem(ConstantVectorSource(offsets))
            angles_plus = builder.AddSystem(Adder(2, hand.n))
            builder.Connect(true, angles_plus.get_input_port(0))
            builder.Connect(zero.get_output_port(), angles_plus.get_input_port(1))
            angles = angles_plus.get_output_port()
        else:
            less = builder.AddSystem(_LessNoise(hand.n, config.sensing.joint_angle_noise, config.sensor_seed, config.control_period,
                                                first=reads == "first reading without noise"))  # fmt: skip
            builder.Connect(angles, less.get_input_port())
            angles = less.get_output_port()
        system = builder.AddNamedSystem("joint_odometry", JointOdometry(hand, network, config.control_period))
        builder.Connect(angles, system.get_input_port())
        builder.Connect(system.get_output_port(), estimator.GetInputPort("joint_pose"))
        return system

    return add


def run(task) -> dict:
    """One run: (case index, model label, its file, trajectory, noise seed, duration [s]) → its row."""
    index, model, path, trajectory, noise_seed, duration = task
    label, changes, reads = CASES[index]
    changes = {**({"calibration": path} if path.endswith(".yaml") else {**NETWORK_MODEL, "checkpoint": path}), **changes}
    own = sensing.add_joint_odometry
    if reads != "encoders":
        sensing.add_joint_odometry = _odometry_reading(reads)
    try:
        row = _run((OCCLUDED, trajectory, model, changes, duration, DEFAULT_HAND, "unmodelled", noise_seed))
    finally:
        sensing.add_joint_odometry = own
    return {"case": label, **{k: row[k] for k in ("model", "trajectory", "noise_seed", "status", "rms_position_error_m")}}


def rows_over_seeds(runs: list[dict]) -> list[dict]:
    """One row per (case, model, trajectory): the mean RMS position error over the noise seeds (None if a run has none) and how many runs held the object."""
    out = {}
    for r in runs:
        row = out.setdefault((r["case"], r["model"], r["trajectory"]), {k: r[k] for k in ("case", "model", "trajectory")} | {"errors": [], "held": 0})
        row["errors"].append(r["rms_position_error_m"])
        row["held"] += r["status"] == "ok"
    for row in out.values():
        row["rms_position_error_m"] = None if None in row["errors"] else float(np.mean(row["errors"]))
    return list(out.values())


def table(result: dict) -> str:
    """Markdown of a saved result: a row per (model, case) it ran, a column per trajectory.

    A cell is the mean RMS position error over the noise seeds and its ratio to the
    calibrated model's as learned on the same trajectory.
    """
    rows = result["rows"]
    trajectories = list(dict.fromkeys(r["trajectory"] for r in rows))
    cell = {(r["model"], r["case"], r["trajectory"]): r for r in rows}
    reference = {t: cell[("calibrated", CASES[0][0], t)]["rms_position_error_m"] for t in trajectories}
    lines = ["| model | taken away | " + " | ".join(trajectories) + " |", "|---|---|" + "---|" * len(trajectories)]
    for model in dict.fromkeys(r["model"] for r in rows):
        for label, _, _ in CASES:
            if (model, label, trajectories[0]) not in cell:
                continue
            cells = []
            for t in trajectories:
                r = cell[(model, label, t)]
                held = "" if r["held"] == len(r["errors"]) else f"held {r['held']} of {len(r['errors'])}"
                error, ref = r["rms_position_error_m"], reference[t]
                ratio = [] if error is None or ref is None else [f"{error / ref:.2f}×"]
                cells.append(f"{mm(error)} ({', '.join(ratio + ([held] if held else []))})" if ratio or held else mm(error))
            lines.append(f"| {model} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=Path("bench-results/docs/learning_unmodelled"),
                        help="the folder benchmarks/calibration.py --scenario unmodelled wrote")  # fmt: skip
    parser.add_argument("--json", default="bench-results/odometry_budget.json", help="where the results are written")
    parser.add_argument("--workers", type=int, default=2, help="processes for the runs (default 2)")
    args = parser.parse_args()
    if not (args.study / "calibration.json").is_file():
        parser.error(f"{args.study} holds no calibration.json: give the folder benchmarks/calibration.py --scenario unmodelled wrote")
    study = json.loads((args.study / "calibration.json").read_text())
    if study["hand"] != "unmodelled":
        parser.error(f"{args.study} is a study of the {study['hand']!r} hand, not the unmodelled one")
    missing = [str(args.study / "calibration" / f) for f in MODELS.values() if not (args.study / "calibration" / f).is_file()]
    if missing:
        parser.error(f"the study has no model of {SECONDS} s of logs: {missing[0]} is missing")
    tasks = [(k, model, str((args.study / "calibration" / f).resolve()), trajectory, seed)
             for k, (_, _, reads) in enumerate(CASES) for model, f in MODELS.items() if reads == "encoders" or f.endswith(".npz")
             for trajectory in study["trajectories"] for seed in study["noise_seeds"] for duration in [study["duration_s"]]]  # fmt: skip
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        runs = list(pool.map(run, tasks))
    rows = rows_over_seeds(runs)
    result = {"study": args.study.resolve().name, "seconds": SECONDS, "noise_seeds": study["noise_seeds"], "rows": rows, "runs": runs,
              "environment": environment()}  # fmt: skip
    save_json(args.json, result)
    print(table(result))


if __name__ == "__main__":
    main()
