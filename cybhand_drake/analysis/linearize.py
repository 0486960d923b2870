"""Linearisation of the complete closed loop about a grasp at rest, with exact derivatives.

The loop is a discrete-time system. The plant (MultibodyPlant, time step h) and the
controller's integrals are two discrete state groups updated by periodic events of
the same period h and offset 0, so one period of the whole loop is one map

    x_{k+1} = f(x_k, w_k),    x = (q (n + 7), v (n + 6), ∫e (6), ∫(φ_cd − P_η φ_m) (3F)),

for a hand of F fingers and n joints (the default hand's 4 and 12: 55 states),
evaluated by :meth:`System.EvalUniquePeriodicDiscreteUpdate` exactly as the Simulator
does it. A loop of a realistic scenario has more discrete states (encoder and camera
buffers, the command hold or delay, the motors) updated at several periods (plant
step, control period, camera frames): its map is taken over their common period
(:func:`loop_period`), by running the Simulator of the converted diagram over it, so
latencies, holds and filters enter the model as states. Drake's ``Linearize`` refuses this loop (it wants a single discrete state
group), so :func:`linearize` differentiates ``f`` itself: the diagram is converted to
AutoDiffXd and the derivatives of one step with respect to the state and the chosen
input are read off (forward mode, exact to round-off, through contact, mapper and
controller). The model is **per time step** (discrete time, dt = h); nothing is
converted to continuous time, except that :func:`continuous_eigenvalues` reports
s = ln(λ)/h for reading time constants.

Tangent coordinates. The object's orientation is a unit quaternion, four numbers for
three degrees of freedom. Differentiating in the raw quaternion adds a direction (its
norm) that the dynamics never use, with a spurious eigenvalue at 1. The linear model
therefore uses the minimal coordinates

    ξ = (Θ_h (n) [rad], δθ_WO (3) [rad], p_WO (3) [m], v (n + 6), ∫e (6), ∫φ (3F), the rest),  2n + 3F + 18 or more,

where δθ_WO is the world-frame rotation perturbation, R_WO = exp([δθ]×) R_WO*, mapped
to the quaternion by q = normalise(1, δθ/2) ⊗ q* (first-order exact) and back by
δθ = 2 v_e / w_e with (w_e, v_e) = q ⊗ q*⁻¹. Everything else is as in the plant
state; the states of sensors and actuators follow the integrals, as they are.

Inputs. The desired pose comes from the trajectory source, a function of time. To
differentiate with respect to it, :func:`build_linearization_loop` builds the loop
with a constant reference at the rest pose and puts an adder between the source and
the controller; its second operand is the diagram input ``object_pose_offset``
(Δx, Δy, Δz [m], Δroll, Δpitch, Δyaw [rad]), zero at the operating point. A second
exported input, ``joint_torque_disturbance`` (n) [N m], is added to the controller's
torque before the plant and serves the loop-at-a-time margins at the actuators.

Operating point. Regularised friction cannot hold a load without slip, so a grasp
"at rest" creeps: the fingertips roll slowly over the object (≈ 1e-3 rad/s in the
joints for the default scenario) while the object stays put. The operating point is
the state reached after ``settle_s`` of simulation with the desired pose held; its
residual c = f(x*) − x* (in tangent coordinates) is reported, and a
:class:`LinearizationWarning` is issued when ‖c‖∞ exceeds the tolerance. The model is
then the first-order Taylor expansion ξ_{k+1} ≈ c + A ξ_k + B w_k; (A, B, C, D)
describe perturbations about the nominal (creeping) motion, which is what they are
checked against.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.systems.analysis import Simulator, Simulator_
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import Adder, MatrixGain

from cybhand_drake.config import CAMERA_SOURCES, ScenarioConfig
from cybhand_drake.diagram import ClosedLoop, build_closed_loop
from cybhand_drake.errors import ConfigError
from cybhand_drake.analysis.tangent import grasp_perturbation, state_to_tangent, tangent_blocks, tangent_names, tangent_to_state
from cybhand_drake.scalar import values_of

__all__ = [
    "LinearizationWarning",
    "INPUTS",
    "OUTPUTS",
    "OperatingPoint",
    "LinearModel",
    "discrete_state",
    "set_discrete_state",
    "closed_loop_step",
    "loop_period",
    "build_linearization_loop",
    "find_operating_point",
    "operating_point_at",
    "tangent_to_state",
    "state_to_tangent",
    "grasp_perturbation",
    "tangent_blocks",
    "tangent_names",
    "linearize",
    "continuous_eigenvalues",
    "nonlinear_response",
]

#: Exported inputs of a linearisation loop: name → (system, input port it is added to,
#: size (None: the whole port), its first entry in that port): the object pose offset adds
#: to u_d, the first six entries of the controller's reference (u_d, u̇_d, ü_d).
INPUTS = {
    "object_pose_offset": ("controller", "object_reference", 6, 0),
    "joint_torque_disturbance": ("joint_torque_to_actuation", "u0", None, 0),
}
#: Outputs a linear model can be asked for. State selections are tangent indices;
#: "joint_torque" is the controller's torque output [N m].
OUTPUTS = ("object_pose", "object_twist", "joint_angles", "joint_torque", "state")

#: Default bound on ‖f(x*) − x*‖∞ per step (mixed units: rad, m, rad/s, m/s, integrals).
#: Drake's Linearize uses 1e-6; the friction creep of a held grasp sits right at that.
EQUILIBRIUM_TOLERANCE = 1e-5


class LinearizationWarning(UserWarning):
    """The operating point is not an equilibrium: the model is a first-order Taylor expansion."""


# -- the one-step map ------------------------------------------------------------------
def discrete_state(context) -> np.ndarray:
    """All discrete state groups of a diagram context, concatenated (float or AutoDiffXd)."""
    return np.concatenate(
        [context.get_discrete_state().get_vector(i).CopyToVector() for i in range(context.num_discrete_state_groups())]
    )


def set_discrete_state(context, x) -> None:
    """Write a concatenated discrete state (as from :func:`discrete_state`) into a context."""
    k = 0
    for i in range(context.num_discrete_state_groups()):
        n = context.get_discrete_state().get_vector(i).size()
        context.get_mutable_discrete_state(i).SetFromVector(x[k : k + n])
        k += n


def loop_period(config: ScenarioConfig) -> float:
    """The common period of every periodic update of a scenario's loop [s].

    The least common multiple of the plant step, the control period and the camera's
    frame period (all whole multiples of the plant step, which the configuration checks).
    """
    steps = config.control_steps
    if config.sensing.object_pose_source in CAMERA_SOURCES:
        steps = math.lcm(steps, round(1.0 / (config.sensing.camera_rate_hz * config.plant.time_step)))
    return steps * config.plant.time_step


def closed_loop_step(diagram, context, x, period: float | None = None) -> np.ndarray:
    """One period of the closed loop from the concatenated discrete state x.

    Every discrete state updates from the same x, as the Simulator updates them;
    float or AutoDiffXd, following the diagram's scalar type.

    Args:
        period: None for a loop whose updates share one period (one
            ``EvalUniquePeriodicDiscreteUpdate``); else the common period [s] of a
            multi-rate loop, which the diagram's Simulator runs through from the
            context's time (a whole multiple of it), leaving the context one period later.

    Returns:
        x_{k+1}, same layout as x: plant (q, v), the controller integrals, the rest.
    """
    set_discrete_state(context, x)
    if period is None:
        values = diagram.EvalUniquePeriodicDiscreteUpdate(context)
        return np.concatenate([values.get_vector(i).CopyToVector() for i in range(values.num_groups())])
    t0 = context.get_time()
    simulator = Simulator_[AutoDiffXd if isinstance(t0, AutoDiffXd) else float](diagram, context)
    simulator.AdvanceTo(values_of(t0) + period)
    return discrete_state(context)


def _period(loop: ClosedLoop) -> float | None:
    """The period argument of :func:`closed_loop_step` for ``loop``: None if it has one rate."""
    period = loop_period(loop.config)
    return None if period == loop.config.plant.time_step else period


# -- the loop to linearise -------------------------------------------------------------------
def build_linearization_loop(config: ScenarioConfig, mapper: LeafSystem | None = None) -> ClosedLoop:
    """The closed loop of ``config`` held at its rest pose, with the inputs of :data:`INPUTS`.

    The trajectory is replaced by the constant rest pose (zero amplitude) and the
    faults are left out (they make the loop time-varying); each entry
    of INPUTS inserts an adder on one connection (on some of its entries) and exports its
    second operand as a diagram input port of that name, to be fixed at zero for simulation.

    Args:
        config: the scenario (gains, mapper choice, plant, grasp).
        mapper: an inverse-Jacobian mapper system, as for ``build_closed_loop``.
    """
    still = dataclasses.replace(config, trajectory=dataclasses.replace(config.trajectory, amplitude=(0.0,) * 6), faults=())
    loop = build_closed_loop(still, mapper=mapper, build=False, noise=False, logs=False)
    builder = loop.builder
    sources = builder.connection_map()
    for name, (dst, dst_port, size, first) in INPUTS.items():
        inp = builder.GetSubsystemByName(dst).GetInputPort(dst_port)
        size = inp.size() if size is None else size
        system, index = sources[(inp.get_system(), inp.get_index())]
        out = system.get_output_port(index)
        builder.Disconnect(out, inp)
        adder = builder.AddNamedSystem(f"{name}_adder", Adder(2, inp.size()))
        builder.Connect(out, adder.get_input_port(0))
        if size == inp.size():
            builder.ExportInput(adder.get_input_port(1), name)
        else:  # the input's entries first … first + size of the port
            place = np.zeros((inp.size(), size))
            place[first : first + size] = np.eye(size)
            embed = builder.AddNamedSystem(f"{name}_entries", MatrixGain(place))
            builder.ExportInput(embed.get_input_port(), name)
            builder.Connect(embed.get_output_port(), adder.get_input_port(1))
        builder.Connect(adder.get_output_port(), inp)
    builder.ExportOutput(loop.controller.GetOutputPort("joint_torque"), "joint_torque")
    return loop.build()


def _fix_inputs(diagram, context, values: dict | None = None) -> None:
    """Fix every exported input at zero, or at ``values[name]`` where given."""
    values = values or {}
    for name in INPUTS:
        port = diagram.GetInputPort(name)
        port.FixValue(context, values.get(name, np.zeros(port.size())))


@dataclass
class OperatingPoint:
    """The state a loop is linearised about.

    Attributes:
        t: time of the operating point [s] (the reference is constant, so only for the record).
        x: (2n + 3F + 19,) concatenated discrete state (plant q (n + 7), v (n + 6), then the integrals (6 + 3F)), and the rest.
        residual: (2n + 3F + 18,) c = f(x*) − x* in tangent coordinates, one step.
        settle_s: simulated time spent reaching x from the planned grasp [s].
    """

    t: float
    x: np.ndarray
    residual: np.ndarray
    settle_s: float

    @property
    def residual_norm(self) -> float:
        """‖f(x*) − x*‖∞ per step (tangent coordinates, mixed units)."""
        return float(np.max(np.abs(self.residual)))


def find_operating_point(loop: ClosedLoop, settle_s: float = 0.3) -> OperatingPoint:
    """Hold the rest pose for ``settle_s`` from the planned grasp, and take the state reached.

    Args:
        loop: a loop from :func:`build_linearization_loop`.
        settle_s: settling time [s]; 0 takes the planned grasp itself (contact forces
            not yet balanced: a clear non-equilibrium).

    Raises:
        ConfigError: the settling simulation fails or the state stops being finite.
    """
    if settle_s < 0:
        raise ConfigError(f"settle time must not be negative, got {settle_s}")
    diagram = loop.diagram
    context = diagram.CreateDefaultContext()
    _fix_inputs(diagram, context)
    loop.set_initial_conditions(context)
    period = loop_period(loop.config)
    settle_s = round(settle_s / period) * period  # on a common tick of every update
    if settle_s > 0:
        try:
            Simulator(diagram, context).AdvanceTo(settle_s)
        except RuntimeError as err:
            raise ConfigError(f"the grasp does not settle at these gains: {str(err).splitlines()[0]}") from None
    x = discrete_state(context)
    if not np.all(np.isfinite(x)):
        raise ConfigError("the grasp does not settle at these gains: the state is not finite")
    return operating_point_at(loop, x, float(context.get_time()), settle_s)


def operating_point_at(loop: ClosedLoop, x: np.ndarray, t: float = 0.0, settle_s: float = 0.0) -> OperatingPoint:
    """An OperatingPoint at discrete state x of ``loop`` (a linearisation loop), with its residual.

    Args:
        loop: a loop from :func:`build_linearization_loop`.
        x: (2n + 3F + 19,) concatenated discrete state.
        t: time [s].
        settle_s: how x was reached [s] (for the record).
    """
    diagram = loop.diagram
    context = diagram.CreateDefaultContext()
    _fix_inputs(diagram, context)
    context.SetTime(t)
    x = np.asarray(x, float)
    residual = state_to_tangent(loop, x, closed_loop_step(diagram, context, x, _period(loop)))
    residual[_clock_tangent_indices(loop)] = 0.0  # a time stamp's advance is no departure from rest
    return OperatingPoint(t=t, x=x, residual=residual, settle_s=float(settle_s))


def _clock_tangent_indices(loop: ClosedLoop) -> np.ndarray:
    """Tangent indices of the discrete states that are clock readings (systems' ``clock_states``)."""
    context = loop.diagram.CreateDefaultContext()
    indices, start = [], 0
    for system in loop.diagram.GetSystems():
        own = system.GetMyContextFromRoot(context)
        size = sum(own.get_discrete_state(g).size() for g in range(own.num_discrete_state_groups()))
        if size and hasattr(system, "clock_states"):
            indices.append(start - 1 + np.asarray(system.clock_states))  # the quaternion's 4 → 3 came before
        start += size
    return np.concatenate(indices).astype(int) if indices else np.zeros(0, int)


# -- the linear model ---------------------------------------------------------------------------
@dataclass
class LinearModel:
    """ξ_{k+1} = A ξ_k + B w_k,  y_k = C ξ_k + D w_k, per time step dt, about an operating point.

    Attributes:
        A: (nξ, nξ) state matrix in tangent coordinates (see the module docstring).
        B: (nξ, m) input matrix of the chosen input.
        C: (p, nξ), D: (p, m): the chosen output.
        dt: time step [s]; the model is discrete-time.
        input_name, output_name: what w and y are (see INPUTS, OUTPUTS).
        input_labels, output_labels: per-channel names with units.
        state_labels: (nξ,) tangent coordinate names with units.
        operating_point: the OperatingPoint.
        is_equilibrium: ‖f(x*) − x*‖∞ ≤ tolerance.
        wall_time_s: time to differentiate the loop (building and settling excluded) [s].
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    input_name: str
    output_name: str
    input_labels: list
    output_labels: list
    state_labels: list
    operating_point: OperatingPoint
    is_equilibrium: bool
    wall_time_s: float

    time_domain = "discrete"

    @property
    def num_states(self) -> int:
        return self.A.shape[0]

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues λ of A (per step), largest modulus first."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.argsort(-np.abs(lam), kind="stable")]

    def to_control(self):
        """The model as a python-control discrete ``StateSpace`` with dt."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, self.dt,
                          inputs=self.input_labels, outputs=self.output_labels, states=self.state_labels)

    def predict(self, xi0, steps: int) -> np.ndarray:
        """Free response y_k = C A^k ξ_0 for k = 0 … steps, shape (steps + 1, p)."""
        out, xi = [], np.asarray(xi0, float)
        for _ in range(steps + 1):
            out.append(self.C @ xi)
            xi = self.A @ xi
        return np.array(out)


def _output_rows(loop: ClosedLoop, output: str):
    """(C selection for a state output (rows of ξ), labels) or (None, labels) for joint_torque."""
    names = tangent_names(loop)
    blocks = tangent_blocks(loop.hand.n, loop.hand.F)
    core = np.arange(blocks["force_integral"].stop)
    if output == "object_pose":
        idx = np.r_[core[blocks["object_position"]], core[blocks["object_rotation"]]]
    elif output == "object_twist":
        idx = np.r_[core[blocks["object_velocity"]], core[blocks["object_angular_velocity"]]]
    elif output == "joint_angles":
        idx = core[blocks["joint_angles"]]
    elif output == "state":
        idx = core
    elif output == "joint_torque":
        return None, [f"tau_{n} [N*m]" for n in loop.hand.joint_names]
    else:
        raise ConfigError(f"unknown output {output!r}; choose one of {OUTPUTS}")
    return idx, [names[i] for i in idx]


def _input_labels(loop: ClosedLoop, name: str) -> list[str]:
    if name == "object_pose_offset":
        return [f"{a}_desired_offset [m]" for a in "xyz"] + [f"{a}_desired_offset [rad]" for a in ("roll", "pitch", "yaw")]
    return [f"tau_disturbance_{n} [N*m]" for n in loop.hand.joint_names]


def linearize(
    loop: ClosedLoop | ScenarioConfig,
    *,
    input: str = "object_pose_offset",
    output: str = "object_pose",
    operating_point: OperatingPoint | None = None,
    settle_s: float = 0.3,
    tolerance: float = EQUILIBRIUM_TOLERANCE,
) -> LinearModel:
    """Linearise the whole closed loop (plant, mapper, controller with its integrals).

    One step of the AutoDiffXd loop is evaluated with derivatives seeded on the 2n + 3F + 18
    tangent coordinates (and those of the sensors' and actuators' states) and the chosen input, so A and B are exact Jacobians of the
    nonlinear one-step map; C and D likewise for the chosen output.

    Args:
        loop: a loop from :func:`build_linearization_loop`, or a scenario to build one
            from (its ``controller`` names the mapper).
        input: a name from :data:`INPUTS`.
        output: a name from :data:`OUTPUTS`.
        operating_point: where to linearise; default :func:`find_operating_point`.
        settle_s: settling time for the default operating point [s].
        tolerance: bound on ‖f(x*) − x*‖∞ per step beyond which the point is called
            a non-equilibrium (the model is still returned, with a warning).

    Raises:
        ConfigError: unknown input or output, or a loop without the linearisation inputs.
    """
    if isinstance(loop, ScenarioConfig):
        loop = build_linearization_loop(loop)
    if input not in INPUTS:
        raise ConfigError(f"unknown input {input!r}; choose one of {tuple(INPUTS)}")
    rows, output_labels = _output_rows(loop, output)
    diagram = loop.diagram
    if not diagram.HasInputPort(input):
        raise ConfigError("this loop has no linearisation inputs; build it with build_linearization_loop")
    op = operating_point if operating_point is not None else find_operating_point(loop, settle_s)

    start = time.perf_counter()
    diagram_ad = diagram.ToAutoDiffXd()
    context = diagram_ad.CreateDefaultContext()
    context.SetTime(op.t)
    n, m = len(op.x) - 1, diagram.GetInputPort(input).size()
    seeded = InitializeAutoDiff(np.zeros(n + m))[:, 0]
    xi, w = seeded[:n], seeded[n:]
    _fix_inputs(diagram_ad, context, {input: w})
    x_seeded = tangent_to_state(loop, op.x, xi)
    x_next = closed_loop_step(diagram_ad, context, x_seeded, _period(loop))
    AB = ExtractGradient(state_to_tangent(loop, op.x, x_next))
    A, B = AB[:, :n], AB[:, n:]
    if rows is None:
        # The output at x*, not where a multi-rate step left the context.
        context.SetTime(op.t)
        set_discrete_state(context, x_seeded)
        CD = ExtractGradient(diagram_ad.GetOutputPort("joint_torque").Eval(context))
        C, D = CD[:, :n], CD[:, n:]
    else:
        C, D = np.eye(n)[rows], np.zeros((len(rows), m))
    wall = time.perf_counter() - start

    is_equilibrium = op.residual_norm <= tolerance
    if not is_equilibrium:
        worst = tangent_names(loop)[int(np.argmax(np.abs(op.residual)))]
        warnings.warn(
            f"operating point is not an equilibrium: ‖f(x*) − x*‖∞ = {op.residual_norm:.2e} per step "
            f"(tolerance {tolerance:.0e}, largest in {worst}); the model is a first-order Taylor "
            "expansion about a moving state",
            LinearizationWarning,
            stacklevel=2,
        )
    return LinearModel(
        A=A,
        B=B,
        C=C,
        D=D,
        dt=loop_period(loop.config),
        input_name=input,
        output_name=output,
        input_labels=_input_labels(loop, input),
        output_labels=output_labels,
        state_labels=tangent_names(loop),
        operating_point=op,
        is_equilibrium=is_equilibrium,
        wall_time_s=wall,
    )


def continuous_eigenvalues(model: LinearModel) -> np.ndarray:
    """s = ln(λ)/dt [1/s] of the per-step eigenvalues λ, for time constants and frequencies."""
    return np.log(model.eigenvalues().astype(complex)) / model.dt


def nonlinear_response(loop: ClosedLoop, operating_point: OperatingPoint, xi0: np.ndarray, steps: int) -> np.ndarray:
    """What the nonlinear loop does with a perturbation ξ_0, to compare with :meth:`LinearModel.predict`.

    The loop is stepped from x* and from φ(ξ_0) side by side, inputs at zero; the
    difference of the two, in tangent coordinates, is the response the linear model
    describes (the nominal run takes the operating point's creep out).

    Args:
        loop: a loop from :func:`build_linearization_loop`.
        operating_point: x* and its time.
        xi0: (2n + 3F + 18,) tangent perturbation (for example from :func:`grasp_perturbation`).
        steps: number of time steps.

    Returns:
        (steps + 1, 2n + 3F + 18) ξ_k of the perturbed run minus ξ_k of the nominal one, k = 0 … steps.
    """
    diagram = loop.diagram
    context = diagram.CreateDefaultContext()
    _fix_inputs(diagram, context)
    context.SetTime(operating_point.t)
    x_star = operating_point.x
    nominal, perturbed, difference = x_star.copy(), tangent_to_state(loop, x_star, np.asarray(xi0, float)), []
    period = loop_period(loop.config)
    for k in range(steps + 1):
        difference.append(state_to_tangent(loop, x_star, perturbed) - state_to_tangent(loop, x_star, nominal))
        # Both runs step from the same time (the camera stamps its frames with it).
        context.SetTime(operating_point.t + k * period)
        nominal = closed_loop_step(diagram, context, nominal, _period(loop))
        context.SetTime(operating_point.t + k * period)
        perturbed = closed_loop_step(diagram, context, perturbed, _period(loop))
    return np.array(difference)
