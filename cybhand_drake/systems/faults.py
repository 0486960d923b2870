"""Faults of the scenario's ``faults`` list, as systems of the loop and timed events of the run.

Every gate is made of Drake's C++ primitives, and only a scenario with faults has any:

- ``camera_dropout``, ``encoder_dropout``, ``force_sensor_stuck`` (hold): between a
  sensor's output and what reads it, y = u outside the fault's window and y = h inside,
  where h is u sampled once at the start (a ``ZeroOrderHold`` whose only update falls
  on ``start``). A dropout holds every output of the camera (its frame and the
  kinematic pose it is matched to, so a frozen frame is the last frame repeated) or of
  the encoders (angles and rates); a stuck force sensor holds one finger's three
  contact-torque channels, from which the controller reads that finger's force.
- ``force_sensor_zero``, ``finger_limp`` (zero): y = u outside the window, 0 on the
  finger's three channels inside: the measured contact torques, or the torque the
  motors apply (after the actuation model, before the plant).
- ``push``: :class:`~cybhand_drake.systems.disturbance.ObjectPush` on the plant's
  applied-force input.
- ``mass_change``: an event of the run, not a system: at ``start`` the simulation sets
  the simulated object's mass to ``scale`` times what it was (and back at the end, if
  the fault has a duration); the controller keeps its nominal mass.

A gate is a ``TrajectoryLinearSystem`` with no state, y = D(t) [u; h], D piecewise
constant over the fault's window (exactly [I 0] outside it, so the loop reads u
unchanged). A limp finger is also announced to the controller: its
``active_fingers`` input comes from a ``TrajectorySource`` of the same windows, and it
holds the object with the other fingers while one is limp (see
:mod:`cybhand_drake.systems.controller`). The controller is told, not left to find out:
the mask follows the fault schedule, as a hand whose motor driver reports the fault.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.systems.primitives import Multiplexer, TrajectoryLinearSystem, TrajectorySource, ZeroOrderHold
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.trajectories import PiecewisePolynomial

from cybhand_drake.config import FaultConfig
from cybhand_drake.systems.wiring import readers, rewire

__all__ = ["HELD", "ZEROED", "add_sensor_dropouts", "add_channel_faults", "finger_active_source", "mass_change_events"]

#: Kinds whose signal freezes at its last value, and the sensor systems whose outputs each
#: holds, the first the loop has (None: force channels). The rate filter reads the held
#: encoder reading, so the estimated rates die away.
HELD = {"camera_dropout": ("camera",), "encoder_dropout": ("encoders",), "force_sensor_stuck": None}
#: Kinds whose finger channels read zero, and the signal: "measured" contact torques or "applied" motor torques.
ZEROED = {"force_sensor_zero": "measured", "finger_limp": "applied"}
#: Period of a hold that samples once [s]: longer than any run.
_ONCE = 1e9
#: A hold is read from this long after its sample [s]: the sample at ``start`` and the
#: updates that read the gate at ``start`` happen together, from the state before them,
#: so the gate must not yet select the hold then (it would read the hold's empty state).
_AFTER_SAMPLE = 1e-9


def _piecewise(windows: list[tuple[float, float]], value: Callable[[float], np.ndarray]) -> PiecewisePolynomial:
    """A piecewise-constant trajectory over the changes of ``windows`` ((start, end) [s]): value(t) from each change on."""
    changes = sorted({0.0, *(t for window in windows for t in window if np.isfinite(t))})
    breaks = changes + [changes[-1] + 1.0]  # the last value holds for ever after

    def matrix(v):
        v = np.asarray(v, float)
        return v.reshape(-1, 1) if v.ndim == 1 else v

    return PiecewisePolynomial.ZeroOrderHold(breaks, [matrix(value(t)) for t in breaks])


def _inside(fault: FaultConfig, t: float) -> bool:
    return fault.start <= t < fault.end


def _gate(builder, name: str, port, fault: FaultConfig, rows: np.ndarray, hold: bool):
    """y = u outside the fault's window; inside it, rows ``rows`` read h (u at the start, ``hold``) or 0.

    Returns:
        the gate's output port (the size of ``port``).
    """
    n = port.size()
    selected = np.zeros((n, n))
    selected[rows, rows] = 1.0
    width = 2 * n if hold else n

    def constant(rows_, cols):
        return PiecewisePolynomial(np.zeros((rows_, cols)))

    window = (fault.start + _AFTER_SAMPLE, fault.end) if hold else (fault.start, fault.end)

    def D(t):
        inside = selected if window[0] <= t < window[1] else np.zeros((n, n))
        return np.hstack([np.eye(n) - inside, inside]) if hold else np.eye(n) - inside

    gate = builder.AddNamedSystem(
        name, TrajectoryLinearSystem(constant(0, 0), constant(0, width), constant(n, 0), _piecewise([window], D))
    )
    if hold:
        sample = builder.AddNamedSystem(f"{name}_sample", ZeroOrderHold(_ONCE, n, fault.start))
        both = builder.AddNamedSystem(f"{name}_inputs", Multiplexer([n, n]))
        builder.Connect(port, sample.get_input_port())
        builder.Connect(port, both.get_input_port(0))
        builder.Connect(sample.get_output_port(), both.get_input_port(1))
        builder.Connect(both.get_output_port(), gate.get_input_port())
    else:
        builder.Connect(port, gate.get_input_port())
    return gate.get_output_port()


def add_sensor_dropouts(builder, faults: tuple[FaultConfig, ...]) -> None:
    """Put a hold after every connected output of the camera / the encoders, for each dropout.

    The sensors are found by name in ``builder`` (the configuration has checked that
    the scenario has them); what read a sensor's output reads the hold's instead.
    """
    for k, fault in enumerate(faults):
        names = HELD.get(fault.kind)
        if names is None:
            continue
        system = builder.GetSubsystemByName(next(n for n in names if builder.HasSubsystemNamed(n)))
        for index in range(system.num_output_ports()):
            source = system.get_output_port(index)
            inputs = readers(builder, source)  # before the hold connects to it too
            if not inputs:
                continue
            held = _gate(builder, f"{fault.kind}_{k}_{source.get_name()}", source, fault, np.arange(source.size()), True)
            rewire(builder, source, held, inputs)


def add_channel_faults(builder: DiagramBuilder, faults: tuple[FaultConfig, ...], signal: str, port: OutputPort,
                       fingers: list[slice]) -> OutputPort:  # fmt: skip
    """Gate the finger channels of ``port`` for each fault on ``signal``.

    Args:
        builder: the loop's DiagramBuilder.
        faults: the scenario's faults (those of other signals are left alone).
        signal: "measured" (the contact torques the controller reads: force_sensor_stuck,
            force_sensor_zero) or "applied" (the motors' torque: finger_limp).
        port: (n,) output port in the hand's joint order [N m].
        fingers: each finger's channels in the port (``HandModel.finger_joints``).

    Returns:
        the port after the gates (``port`` itself when no fault is on it).
    """
    for k, fault in enumerate(faults):
        stuck = fault.kind == "force_sensor_stuck" and signal == "measured"
        if stuck or ZEROED.get(fault.kind) == signal:
            port = _gate(builder, f"{fault.kind}_{k}", port, fault, np.arange(port.size())[fingers[fault.finger - 1]], hold=stuck)
    return port


def finger_active_source(builder, faults: tuple[FaultConfig, ...], fingers: int):
    """The ``active_fingers`` schedule (F,): 0 for a finger while it is limp, 1 otherwise; None without a limp finger."""
    limp = [fault for fault in faults if fault.kind == "finger_limp"]
    if not limp:
        return None

    def active(t):
        mask = np.ones(fingers)
        for fault in limp:
            if _inside(fault, t):
                mask[fault.finger - 1] = 0.0
        return mask

    source = builder.AddNamedSystem("active_fingers", TrajectorySource(_piecewise([(f.start, f.end) for f in limp], active)))
    return source.get_output_port()


def mass_change_events(plant, body, faults: tuple[FaultConfig, ...]) -> list[tuple[float, Callable]]:
    """The timed events of the mass changes: (time [s], action(root context)), in time order.

    At ``start`` the body's mass in the plant's context becomes ``scale`` times what it
    is then (Drake keeps the unit inertia, so the rotational inertia scales with it); at
    the end of a fault with a duration it goes back.
    """
    events = []
    for fault in faults:
        if fault.kind != "mass_change":
            continue
        before = {}

        def jump(root, fault=fault, before=before):
            context = plant.GetMyMutableContextFromRoot(root)
            before["mass"] = body.get_mass(context)
            body.SetMass(context, fault.scale * before["mass"])

        def restore(root, before=before):
            body.SetMass(plant.GetMyMutableContextFromRoot(root), before["mass"])

        events.append((fault.start, jump))
        if np.isfinite(fault.end):
            events.append((fault.end, restore))
    return sorted(events, key=lambda event: event[0])
