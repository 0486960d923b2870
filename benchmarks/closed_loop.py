"""Closed-loop wall time against the plant alone, side by side in one run.

The 5 s paper scenario with each inverse-Jacobian mapper (analytic, damped least
squares, neural with the shipped checkpoint), against the same plant started in the
same grasp and driven by (a) a zero-torque source and (b) a constant torque that
keeps squeezing the object (the same contact work as the closed loop, without a
controller). Medians of several repeats, with their interquartile range.

    python benchmarks/closed_loop.py [--repeats 3] [--duration 5] [--json bench-results/closed_loop.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from common import spread
from cybhand_drake.config import CONTROLLERS, ScenarioConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.models import make_plant


def _time_simulation(diagram, set_state, duration) -> float:
    """Wall time [s] of simulating ``duration`` [s] from the state ``set_state`` puts in."""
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


def measure(repeats: int = 3, duration: float = 5.0) -> dict:
    """Wall times of every case, interleaved so that machine load affects each alike.

    Returns:
        dict: per case the spread of the wall time [s], real-time factor and cost per
        1 ms step [µs] (of the medians), and the closed-loop / plant-alone ratios.
    """
    base = ScenarioConfig()
    reference = build_closed_loop(base)
    context = reference.diagram.CreateDefaultContext()
    reference.set_initial_conditions(context)
    holding = reference.controller.GetOutputPort("joint_torque").Eval(reference.controller.GetMyContextFromRoot(context))

    cases = {"plant_zero_torque": plant_alone(base, np.zeros(12)), "plant_holding_torque": plant_alone(base, holding)}
    for controller in CONTROLLERS:
        loop = build_closed_loop(ScenarioConfig(controller=controller))
        cases[f"closed_loop_{controller}"] = (loop.diagram, loop.set_initial_conditions)
    times = {name: [] for name in cases}
    for _ in range(repeats):
        for name, (diagram, set_state) in cases.items():
            times[name].append(_time_simulation(diagram, set_state, duration))
    wall = {name: spread(v) for name, v in times.items()}
    median = {name: w["median"] for name, w in wall.items()}
    steps = duration / base.plant.time_step
    result = {
        "duration_s": duration,
        "repeats": repeats,
        "wall_time_s": wall,
        "real_time_factor": {name: duration / t for name, t in median.items()},
        "step_us": {name: t / steps * 1e6 for name, t in median.items()},
    }
    for controller in CONTROLLERS:
        closed = median[f"closed_loop_{controller}"]
        result[f"closed_loop_over_plant_only_{controller}"] = closed / median["plant_zero_torque"]
        result[f"closed_loop_over_holding_plant_{controller}"] = closed / median["plant_holding_torque"]
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--json", default="bench-results/closed_loop.json")
    args = parser.parse_args()
    result = measure(args.repeats, args.duration)
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"{'case':28s} {'wall [s]':>9s} {'× real time':>12s} {'µs/step':>9s}")
    for name, w in result["wall_time_s"].items():
        print(f"{name:28s} {w['median']:9.3f} {result['real_time_factor'][name]:12.2f} {result['step_us'][name]:9.1f}")


if __name__ == "__main__":
    main()
