"""Closed-loop wall time against the plant alone, side by side in one run.

The 5 s paper scenario with each inverse-Jacobian mapper, against the same plant
started in the same grasp and driven by (a) a zero-torque source, as the issue
asks, and (b) a constant torque that keeps squeezing the object (the same contact
work as the closed loop, without a controller). Medians of several repeats.

    python benchmarks/closed_loop.py [--repeats 3] [--duration 5] [--out bench-results]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.models import make_plant
from cybhand_drake.simulation import environment


def _time_simulation(diagram, set_state, duration) -> float:
    context = diagram.CreateDefaultContext()
    set_state(context)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - start


def plant_alone(config: ScenarioConfig, torque: np.ndarray):
    """The simulated plant with a constant actuation input, and a state setter."""
    loop = build_closed_loop(config)
    builder = DiagramBuilder()
    plant, _ = make_plant(config.plant, config.grasp.object, builder)
    B = plant.MakeActuationMatrix()[loop.hand.hand_v, :]
    source = builder.AddSystem(ConstantVectorSource(B.T @ torque))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()

    def set_state(context):
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), loop.initial_state())

    return diagram, set_state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", default="bench-results")
    args = parser.parse_args()

    base = ScenarioConfig()
    reference = build_closed_loop(base)
    context = reference.diagram.CreateDefaultContext()
    reference.set_initial_conditions(context)
    holding = reference.controller.GetOutputPort("joint_torque").Eval(reference.controller.GetMyContextFromRoot(context))

    cases = {"plant_zero_torque": plant_alone(base, np.zeros(12)), "plant_holding_torque": plant_alone(base, holding)}
    for controller in ("analytic", "dls"):
        loop = build_closed_loop(ScenarioConfig(controller=controller))
        cases[f"closed_loop_{controller}"] = (loop.diagram, loop.set_initial_conditions)
    times = {name: [] for name in cases}
    for _ in range(args.repeats):  # interleaved, so machine load affects every case alike
        for name, (diagram, set_state) in cases.items():
            times[name].append(_time_simulation(diagram, set_state, args.duration))
    median = {name: statistics.median(v) for name, v in times.items()}
    result = {
        "duration_s": args.duration,
        "repeats": args.repeats,
        "wall_time_s_median": median,
        "real_time_factor": {name: args.duration / t for name, t in median.items()},
        "step_us": {name: t / args.duration * 1e3 * base.plant.time_step * 1e3 for name, t in median.items()},
        "closed_loop_over_plant_only_analytic": median["closed_loop_analytic"] / median["plant_zero_torque"],
        "closed_loop_over_plant_only_dls": median["closed_loop_dls"] / median["plant_zero_torque"],
        "closed_loop_over_holding_plant_analytic": median["closed_loop_analytic"] / median["plant_holding_torque"],
        "environment": environment(),
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "closed_loop.json").write_text(json.dumps(result, indent=2))
    print(f"{'case':28s} {'wall [s]':>9s} {'× real time':>12s} {'µs/step':>9s}")
    for name in cases:
        print(f"{name:28s} {median[name]:9.3f} {result['real_time_factor'][name]:12.2f} {result['step_us'][name]:9.1f}")
    print(f"closed loop / plant alone (zero torque): analytic {result['closed_loop_over_plant_only_analytic']:.1f}×, "
          f"dls {result['closed_loop_over_plant_only_dls']:.1f}×")


if __name__ == "__main__":
    main()
