"""Closed-loop wall time against the plant alone, side by side in one run.

The 5 s paper scenario with each inverse-Jacobian mapper (analytic, damped least
squares, neural with the shipped checkpoint), against the same plant started in the
same grasp and driven by (a) a zero-torque source and (b) a constant torque that
keeps squeezing the object (static contacts, without a controller), (c) the joint
torques the analytic closed loop applied, recorded at every step and replayed open
loop (the same moving contacts and solver work, without a controller), and (d) the closed loop's wiring with do-nothing Python systems
(:func:`python_floor`): what the framework charges for the loop's Python LeafSystems
before any arithmetic. The Python callbacks per step of each loop are counted
(:func:`python_callbacks_per_step`). Medians of several repeats, with their interquartile range.

    python benchmarks/closed_loop.py [--repeats 3] [--duration 5] [--json bench-results/closed_loop.json]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, MatrixGain, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from common import save_json, spread
from cybhand_drake.config import CONTROLLERS, ScenarioConfig
from cybhand_drake.diagram import build_closed_loop, joint_contact_torques
from cybhand_drake.models import make_plant
from cybhand_drake.kernels import term_layout
from cybhand_drake.systems.contact_sensor import ContactLog
from cybhand_drake.systems.controller import add_controller, integral_size
from cybhand_drake.systems.mapper import joint_motion_size
from cybhand_drake.systems.trajectory import REFERENCE, trajectory_source


def _time_simulation(diagram, set_state, duration) -> tuple[float, float]:
    """(wall, CPU) time [s] of simulating ``duration`` [s] from the state ``set_state`` puts in.

    The process's CPU time does not count the time the process waits for a core, so
    on a shared machine its ratios are steadier than those of the wall time.
    """
    context = diagram.CreateDefaultContext()
    set_state(context)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    start, start_cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - start, time.process_time() - start_cpu


def plant_alone(config: ScenarioConfig, torque: np.ndarray, times: np.ndarray | None = None):
    """The simulated plant driven open loop by joint torques [N m], and a state setter.

    Args:
        torque: (12,) a constant torque, or (n, 12) one per sample time.
        times: None for a constant torque, else (n,) sample times [s]; each torque is
            held until the next (a zero-order hold, as the discrete plant samples it).
    """
    loop = build_closed_loop(config)
    builder = DiagramBuilder()
    plant, _ = make_plant(config.plant, config.grasp.object, builder)
    B = plant.MakeActuationMatrix()[loop.hand.hand_v, :]
    if times is None:
        source = ConstantVectorSource(B.T @ torque)
    else:
        source = TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, B.T @ torque.T))
    source = builder.AddSystem(source)
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()

    def set_state(context):
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), loop.initial_state())

    return diagram, set_state


def python_floor(config: ScenarioConfig, torque: np.ndarray):
    """The closed loop's wiring with do-nothing Python systems, and a state setter.

    The loop's own C++ parts (the sinusoid source, the contact-torque multiplexer, the
    actuation gain, the loggers) and its contact log (a copy of the contact results
    per log period) with a mapper and a controller (wired with its C++ integral states
    by :func:`~cybhand_drake.systems.controller.add_controller`) that have the same ports
    as :func:`build_closed_loop` makes, whose callbacks only read their inputs and write
    constant outputs (the controller: the torque that holds the grasp, so the contacts
    do the same work). Its cost over the plant is what the loop's Python LeafSystems
    cost through the framework before any arithmetic.
    """
    loop = build_closed_loop(config, build=False)
    builder = DiagramBuilder()
    plant, _ = make_plant(config.plant, config.grasp.object, builder)
    nx = plant.num_multibody_states()
    source = builder.AddSystem(trajectory_source(loop.reference))
    mapper = builder.AddSystem(_ConstantMapper(nx, loop.hand.n))
    control = add_controller(builder, _ConstantController(nx, loop.hand, torque), config.plant.time_step)
    controller = control.controller
    contacts = builder.AddSystem(ContactLog(loop.hand, config.simulation.log_period))
    B = plant.MakeActuationMatrix()[loop.hand.hand_v, :]
    to_actuation = builder.AddSystem(MatrixGain(B.T))
    state = plant.get_state_output_port()
    builder.Connect(state, mapper.get_input_port(0))
    builder.Connect(state, controller.get_input_port(0))
    builder.Connect(source.GetOutputPort(REFERENCE), controller.GetInputPort("object_reference"))
    builder.Connect(mapper.get_output_port(0), controller.GetInputPort("joint_motion"))
    builder.Connect(plant.get_contact_results_output_port(), contacts.get_input_port())
    builder.Connect(joint_contact_torques(builder, plant, loop.hand), control.contact_torques)
    builder.Connect(control.torque, to_actuation.get_input_port())
    builder.Connect(to_actuation.get_output_port(), plant.get_actuation_input_port())
    for port in (state, source.GetOutputPort(REFERENCE), control.torque):
        LogVectorOutput(port, builder, config.simulation.log_period)
    diagram = builder.Build()

    def set_state(context):
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), loop.initial_state())

    return diagram, set_state


class _ConstantMapper(LeafSystem):
    def __init__(self, nx, n):
        super().__init__()
        self._size = joint_motion_size(n)
        self._state = self.DeclareVectorInputPort("plant_state", nx)
        self.DeclareVectorOutputPort("joint_motion", self._size, self._output, {self._state.ticket()})

    def _output(self, context, out):
        self._state.Eval(context)
        out.SetFromVector(np.zeros(self._size))


class _ConstantController(LeafSystem):
    def __init__(self, nx, hand, torque):
        super().__init__()
        self.term_layout = layout = term_layout(hand.F, hand.J, hand.n)
        sizes = (("plant_state", nx), ("object_reference", 18), ("joint_motion", joint_motion_size(hand.n)),
                 ("integral", integral_size(hand.F)))  # fmt: skip
        self._inputs = [self.DeclareVectorInputPort(name, size) for name, size in sizes]
        self._terms = np.zeros(layout.size)
        self._terms[layout.torque] = torque
        self.DeclareVectorOutputPort("control_terms", layout.size, self._output, {port.ticket() for port in self._inputs})

    def _output(self, context, out):
        for port in self._inputs:
            port.Eval(context)
        out.SetFromVector(self._terms)


def python_callbacks_per_step(diagram, set_state, time_step: float, steps: int = 500) -> dict:
    """Calls from the framework into Python per plant step, counted over ``steps`` steps.

    A profile hook sees every call into a builtin (which is how pybind11's bindings,
    ``AdvanceTo`` and ``Eval`` among them, appear to Python) and every Python function
    call. A Python call made while a builtin is running, with that builtin's caller
    as its caller frame, is a callback from C++ into Python: output and cache
    calculations, discrete updates, publishes, nested ones included (a port the
    controller evaluates that runs the mapper's calculation counts too).

    Returns:
        {"per_step": callbacks per step, "by_function": {qualified name: calls per step}}.
    """
    context = diagram.CreateDefaultContext()
    set_state(context)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.05)  # past any one-off work
    counts: dict[str, int] = {}
    in_builtin = []  # caller frames of the builtins now running

    def profile(frame, event, arg):
        if event == "c_call":
            in_builtin.append(frame)
        elif event in ("c_return", "c_exception"):
            in_builtin.pop()
        elif event == "call" and in_builtin and frame.f_back is in_builtin[-1]:
            name = frame.f_code.co_qualname
            counts[name] = counts.get(name, 0) + 1

    end = context.get_time() + steps * time_step
    sys.setprofile(profile)
    try:
        simulator.AdvanceTo(end)
    finally:
        sys.setprofile(None)
    return {"per_step": sum(counts.values()) / steps, "by_function": {k: v / steps for k, v in sorted(counts.items())}}


def recorded_torques(config: ScenarioConfig, duration: float):
    """The joint torques [N m] of a closed-loop run at every plant step, their times [s] and the final state."""
    loop = build_closed_loop(config, build=False)
    logger = LogVectorOutput(loop.controller.GetOutputPort("joint_torque"), loop.builder, config.plant.time_step)
    loop.build()
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    Simulator(loop.diagram, context).AdvanceTo(duration)
    log = logger.FindLog(context)
    times, keep = np.unique(log.sample_times(), return_index=True)
    return times, log.data().T[keep], loop.plant.GetPositions(loop.plant.GetMyContextFromRoot(context))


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

    sample_times, torques, closed_q = recorded_torques(base, duration)
    cases = {
        "plant_zero_torque": plant_alone(base, np.zeros(12)),
        "plant_holding_torque": plant_alone(base, holding),
        "plant_replayed_torque": plant_alone(base, torques, sample_times),
        "python_floor": python_floor(base, holding),
    }
    # How closely the open-loop replay retraces the closed loop (same contacts, same work).
    replay, set_replay = cases["plant_replayed_torque"]
    replay_context = replay.CreateDefaultContext()
    set_replay(replay_context)
    Simulator(replay, replay_context).AdvanceTo(duration)
    replay_plant = replay.GetSubsystemByName("plant")
    replay_q = replay_plant.GetPositions(replay_plant.GetMyContextFromRoot(replay_context))
    hand = reference.hand
    for controller in CONTROLLERS:
        loop = build_closed_loop(ScenarioConfig(controller=controller))
        cases[f"closed_loop_{controller}"] = (loop.diagram, loop.set_initial_conditions)
    times = {name: [] for name in cases}
    cpu_times = {name: [] for name in cases}
    for _ in range(repeats):
        for name, (diagram, set_state) in cases.items():
            wall_s, cpu_s = _time_simulation(diagram, set_state, duration)
            times[name].append(wall_s)
            cpu_times[name].append(cpu_s)
    wall = {name: spread(v) for name, v in times.items()}
    cpu = {name: spread(v) for name, v in cpu_times.items()}
    median = {name: w["median"] for name, w in wall.items()}
    median_cpu = {name: c["median"] for name, c in cpu.items()}
    steps = duration / base.plant.time_step
    result = {
        "duration_s": duration,
        "repeats": repeats,
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "real_time_factor": {name: duration / t for name, t in median.items()},
        "step_us": {name: t / steps * 1e6 for name, t in median.items()},
        "step_cpu_us": {name: t / steps * 1e6 for name, t in median_cpu.items()},
    }
    result["python_floor_over_plant_only"] = median["python_floor"] / median["plant_zero_torque"]
    # The two loops' steps differ by a fraction, so their ratio takes more repeats than the others.
    result.update(realistic_cost(max(repeats, REALISTIC_REPEATS), duration))
    result["python_callbacks"] = {
        name: python_callbacks_per_step(*cases[name], base.plant.time_step)
        for name in ("python_floor", *(f"closed_loop_{c}" for c in CONTROLLERS))
    }
    result["replay_final_object_offset_m"] = float(
        np.linalg.norm(replay_q[hand.object_position_q] - closed_q[hand.object_position_q])
    )
    for controller in CONTROLLERS:
        closed = median[f"closed_loop_{controller}"]
        result[f"closed_loop_over_plant_only_{controller}"] = closed / median["plant_zero_torque"]
        result[f"closed_loop_over_plant_only_cpu_{controller}"] = median_cpu[f"closed_loop_{controller}"] / median_cpu["plant_zero_torque"]
        result[f"closed_loop_over_holding_plant_{controller}"] = closed / median["plant_holding_torque"]
        result[f"closed_loop_over_replayed_plant_{controller}"] = closed / median["plant_replayed_torque"]
    return result


#: Repeats of the realistic-against-ideal comparison, at least.
REALISTIC_REPEATS = 5


def realistic_cost(repeats: int, duration: float) -> dict:
    """A step of the shipped realistic scenario against an ideal one, both analytic, side by side, over ``duration`` [s].

    Returns:
        {"realistic_step_us", "ideal_step_us" (medians, µs per plant step), "realistic_over_ideal_step",
        "python_callbacks_per_step_realistic"}.
    """
    from cybhand_drake.scenarios import resolve_scenario

    loops = {"ideal": build_closed_loop(ScenarioConfig()), "realistic": build_closed_loop(resolve_scenario("realistic"))}
    times = {name: [] for name in loops}
    for _ in range(repeats):
        for name, loop in loops.items():
            times[name].append(_time_simulation(loop.diagram, loop.set_initial_conditions, duration)[0])
    steps = duration / ScenarioConfig().plant.time_step
    step = {name: float(np.median(t)) / steps * 1e6 for name, t in times.items()}
    realistic = loops["realistic"]
    return {
        "realistic_step_us": step["realistic"],
        "ideal_step_us": step["ideal"],
        "realistic_over_ideal_step": step["realistic"] / step["ideal"],
        "python_callbacks_per_step_realistic": python_callbacks_per_step(
            realistic.diagram, realistic.set_initial_conditions, realistic.config.plant.time_step, 300
        )["per_step"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--json", default="bench-results/closed_loop.json")
    args = parser.parse_args()
    result = measure(args.repeats, args.duration)
    save_json(args.json, result)
    print(f"{'case':28s} {'wall [s]':>9s} {'× real time':>12s} {'µs/step':>9s} {'CPU µs/step':>12s} {'callbacks/step':>15s}")
    for name, w in result["wall_time_s"].items():
        callbacks = result["python_callbacks"].get(name, {}).get("per_step", float("nan"))
        print(f"{name:28s} {w['median']:9.3f} {result['real_time_factor'][name]:12.2f} {result['step_us'][name]:9.1f} "
              f"{result['step_cpu_us'][name]:12.1f} {callbacks:15.2f}")


if __name__ == "__main__":
    main()
