"""Between the controller's torque and the joints: hold, delay, motor lag, limits, joint friction.

All of it is made of Drake's C++ primitives (no Python call per step), added by
:func:`add_actuation` only where the scenario asks for it:

    joint_torque ─> ZeroOrderHold (control period) or DiscreteTimeDelay (delay_steps
                    periods) ─> motor lag (discrete LinearSystem at the plant step)
                 ─> Saturation (±torque_limit) ─> the plant's actuation

The motor lag is τ_{k+1} = a τ_k + (1 − a) τ_cmd,k with a = exp(−2π f h): the exact
discretisation of a first-order lag of bandwidth f for a command held over the plant
step h (a continuous filter would bring an integrator into the discrete loop). Joint
dry friction (plant only, :func:`add_joint_friction`) is the regularised Coulomb law
τ_f = −clamp(τ_c Θ̇ / v_s, −τ_c, τ_c) with v_s = :data:`COULOMB_SLIP_SPEED`, a gain and a
saturation on the plant's joint rates into its applied generalized forces.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import DiscreteTimeDelay, LinearSystem, MatrixGain, Saturation, ZeroOrderHold

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.systems.lowpass import filter_pole

__all__ = ["COULOMB_SLIP_SPEED", "add_actuation", "add_joint_friction", "delivered"]

#: Joint speed below which the regularised dry friction is viscous [rad/s]. The explicit
#: friction torque of a discrete plant is stable while τ_c h / (v_s J) < 2 for the
#: joint's inertia J; 0.05 rad/s keeps that for τ_c ≤ 0.01 N m at 1 ms with the fingers' inertia.
COULOMB_SLIP_SPEED = 0.05


def delivered(builder: DiagramBuilder, config: ScenarioConfig, port: OutputPort, prefix: str = "") -> tuple[OutputPort, OutputPort]:
    """Add the scenario's hold or delay, then its motor lag, after ``port``: a command as the motors deliver it.

    Args:
        builder: the loop's DiagramBuilder.
        config: the scenario (its ``actuation`` section, the control period, the plant step).
        port: a command the controller outputs at the control period.
        prefix: put before the systems' names (``command_delay``, ``command_hold``,
            ``motor_lag``), for a second signal through the same model.

    Returns:
        The output port of the command as the motors receive it (held and delayed),
        and that of what they deliver (lagged); both are ``port`` itself when the
        scenario has no actuation model.
    """
    actuation = config.actuation
    commanded = port
    period = config.control_period
    n = port.size()
    if actuation.delay_steps > 0:
        delay = builder.AddNamedSystem(f"{prefix}command_delay", DiscreteTimeDelay(period, actuation.delay_steps, n))
        builder.Connect(commanded, delay.get_input_port())
        commanded = delay.get_output_port()
    elif config.control_steps > 1:
        hold = builder.AddNamedSystem(f"{prefix}command_hold", ZeroOrderHold(period, n))
        builder.Connect(commanded, hold.get_input_port())
        commanded = hold.get_output_port()
    lagged = commanded
    if actuation.bandwidth_hz > 0:
        h = config.plant.time_step
        a = filter_pole(actuation.bandwidth_hz, h)
        motors = builder.AddNamedSystem(
            f"{prefix}motor_lag", LinearSystem(a * np.eye(n), (1 - a) * np.eye(n), np.eye(n), np.zeros((n, n)), h)
        )
        builder.Connect(lagged, motors.get_input_port())
        lagged = motors.get_output_port()
    return commanded, lagged


def add_actuation(builder: DiagramBuilder, config: ScenarioConfig, torque_port: OutputPort) -> tuple[OutputPort, OutputPort]:
    """Add the scenario's hold, delay, motor lag and torque limit after ``torque_port``.

    Args:
        builder: the loop's DiagramBuilder.
        config: the scenario (its ``actuation`` section, the control period).
        torque_port: the controller's commanded joint torque (n) [N m].

    Returns:
        The output port of the command as the motors receive it (held and delayed).
        The output port of the torque they apply (lagged and limited); both are
            ``torque_port`` itself when the scenario has no actuation model.
    """
    commanded, applied = delivered(builder, config, torque_port)
    limit = config.actuation.torque_limit
    if limit is not None:
        limits = np.full(torque_port.size(), limit)
        saturation = builder.AddNamedSystem("torque_limit", Saturation(-limits, limits))
        builder.Connect(applied, saturation.get_input_port())
        applied = saturation.get_output_port()
    return commanded, applied


def add_joint_friction(builder, plant, friction: float) -> None:
    """Dry friction of ``friction`` [N m] on every hand joint of ``plant`` (the velocities before the object's six), through its applied generalized forces."""
    nq, nv = plant.num_positions(), plant.num_velocities()
    n = nv - 6
    select = np.zeros((nv, nq + nv))
    select[:n, nq : nq + n] = -np.eye(n) * friction / COULOMB_SLIP_SPEED
    gain = builder.AddNamedSystem("joint_friction_gain", MatrixGain(select))
    limit = np.r_[np.full(n, friction), np.zeros(nv - n)]
    clamp = builder.AddNamedSystem("joint_friction", Saturation(-limit, limit))
    builder.Connect(plant.get_state_output_port(), gain.get_input_port())
    builder.Connect(gain.get_output_port(), clamp.get_input_port())
    builder.Connect(clamp.get_output_port(), plant.get_applied_generalized_force_input_port())
