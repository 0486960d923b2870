"""The object trajectory source: desired pose of the object and its time derivatives.

Orientation is represented by Drake's roll-pitch-yaw angles (the paper's
u = (p_x, p_y, p_z, p_θ, p_φ, p_ψ)): R_WO = R_z(yaw) R_y(pitch) R_x(roll). The source
gives u, u̇ and ü in those coordinates; the controller turns the angle rates into the
world-frame angular velocity ω_WO and acceleration α_WO in its compiled step
(:func:`cybhand_drake.kernels.rpy_to_angular`, also :func:`desired_twist`).

A reference is any callable t ↦ (u, u̇, ü). The configured sinusoid runs in Drake's
own C++ systems (:func:`sinusoid_source`: ``Sine`` plus the rest pose), so it costs no
Python call per step; :class:`ObjectTrajectorySource` serves any other reference (a
callable, a Drake ``Trajectory`` through :class:`TrajectoryReference`) with the same
ports and, for a sinusoid, the same values. Both give u, u̇ and ü on a port each
(:data:`PORTS`) and stacked on one (:data:`REFERENCE`), which the controller reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector_, Diagram, DiagramBuilder, LeafSystem_, ValueProducer
from pydrake.systems.primitives import Adder, ConstantVectorSource, Multiplexer, Sine
from pydrake.systems.scalar_conversion import TemplateSystem
from pydrake.trajectories import Trajectory

from cybhand_drake.config import TrajectoryConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.kernels import rpy_to_angular
from cybhand_drake.scalar import SCALARS, as_scalar, values_of

__all__ = [
    "PORTS",
    "REFERENCE",
    "SinusoidReference",
    "TrajectoryReference",
    "ExplorationReference",
    "segment_offset",
    "draw_segment",
    "random_direction",
    "ObjectTrajectorySource",
    "ObjectTrajectorySource_",
    "sinusoid_source",
    "trajectory_source",
    "desired_twist",
]

#: Output ports of every trajectory source: u (p_WO [m], roll-pitch-yaw [rad]), u̇, ü.
PORTS = ("object_pose_desired", "object_pose_rate_desired", "object_pose_acceleration_desired")
#: The output port of every trajectory source with the three stacked: (u, u̇, ü) (18,).
REFERENCE = "object_reference"


def desired_twist(u, u_dot, u_ddot) -> tuple[np.ndarray, np.ndarray]:
    """The twist (v_WO, ω_WO) and acceleration (a_WO, α_WO) in W of a pose u and its rates, each (6,)."""
    omega, alpha = rpy_to_angular(np.asarray(u[3:], float), np.asarray(u_dot[3:], float), np.asarray(u_ddot[3:], float))
    return np.r_[u_dot[:3], omega], np.r_[u_ddot[:3], alpha]


@dataclass(frozen=True)
class SinusoidReference:
    """u(t) = u_0 + a sin(2π t / T + φ) on each of the six pose coordinates.

    Attributes:
        offset: u_0 (6,), the pose at rest: position [m], roll-pitch-yaw [rad].
        amplitude: a (6,) [m, rad].
        period: T [s].
        phase: φ [rad].
    """

    offset: tuple
    amplitude: tuple
    period: float
    phase: float = 0.0

    @property
    def frequency(self) -> float:
        """ω = 2π / T [rad/s]."""
        return 2 * math.pi / self.period

    @classmethod
    def from_config(cls, config: TrajectoryConfig, offset) -> "SinusoidReference":
        """The configured sinusoid about the rest pose ``offset`` (6,)."""
        return cls(tuple(offset), tuple(config.amplitude), config.period, config.phase)

    def __call__(self, t: float):
        """(u, u̇, ü), each (6,), at time t [s]."""
        a, w = np.asarray(self.amplitude, float), self.frequency
        s, c = math.sin(w * t + self.phase), math.cos(w * t + self.phase)
        return np.asarray(self.offset, float) + s * a, (c * w) * a, (-s * w * w) * a


class TrajectoryReference:
    """Any Drake ``Trajectory`` with 6 rows (x, y, z [m], roll, pitch, yaw [rad]) as a reference."""

    def __init__(self, trajectory: Trajectory):
        if trajectory.rows() != 6 or trajectory.cols() != 1:
            raise ConfigError(f"a pose trajectory needs 6×1 values, got {trajectory.rows()}×{trajectory.cols()}")
        self.trajectory = trajectory
        self._dot = trajectory.MakeDerivative(1)
        self._ddot = trajectory.MakeDerivative(2)

    def __call__(self, t: float):
        """(u, u̇, ü), each (6,), at time t [s]."""
        return self.trajectory.value(t)[:, 0], self._dot.value(t)[:, 0], self._ddot.value(t)[:, 0]


def segment_offset(kind: str, amplitude, period: float, t: float):
    """(δu, δu̇, δü), each (6,), of one exploration segment at time t ∈ [0, T] of it.

    A "sinusoid" is a sin(2π t / T); a "displacement" goes to a and back,
    a (1 − cos(2π t / T)) / 2. Both are zero at t = 0 and t = T; the displacement's rate
    is zero there too, the sinusoid's is 2π a / T (a step, as the paper's sinusoid has
    at its start).

    Args:
        kind: "sinusoid" or "displacement"; amplitude: a (6,) [m, rad]; period: T [s].
    """
    a, w = np.asarray(amplitude, float), 2 * np.pi / period
    phase = 2 * np.pi * t / period
    s, c = np.sin(phase), np.cos(phase)
    if kind == "sinusoid":
        return s * a, (c * w) * a, (-s * w * w) * a
    return (0.5 * (1 - c)) * a, (0.5 * s * w) * a, (0.5 * c * w * w) * a


def draw_segment(
    rng: np.random.Generator, scale: np.ndarray, period_range: tuple[float, float], sinusoid_fraction: float
) -> dict:
    """One random segment {"kind", "amplitude" (6,), "period" [s]} inside a range.

    A sinusoid (share ``sinusoid_fraction``) on a random direction, a third of them
    on a single axis, of 0.2–1 times the range; else a displacement to a random pose
    in the range (uniform in its volume).

    Args:
        rng: a numpy Generator.
        scale: (6,) the range on each pose coordinate [m, rad].
        period_range: (shortest, longest) period [s].
        sinusoid_fraction: the share of sinusoids.
    """
    period = float(rng.uniform(*period_range))
    if rng.uniform() < sinusoid_fraction:
        amplitude = rng.uniform(0.2, 1.0) * random_direction(rng, scale, single_axis=rng.uniform() < 0.3)
        return {"kind": "sinusoid", "amplitude": amplitude.tolist(), "period": period}
    target = rng.uniform() ** (1 / 6) * random_direction(rng, scale, single_axis=False)
    return {"kind": "displacement", "amplitude": target.tolist(), "period": period}


def random_direction(rng, scale, single_axis: bool) -> np.ndarray:
    """A unit direction in range-scaled pose space, times the range ``scale`` (6,)."""
    if single_axis:
        d = np.zeros(6)
        d[rng.integers(6)] = rng.choice([-1.0, 1.0])
    else:
        d = rng.standard_normal(6)
        d /= np.linalg.norm(d)
    return d * scale


class ExplorationReference:
    """Exploration about a rest pose: random segments back to back, each a sinusoid or a displacement.

    The segments are drawn as the training patterns' trajectories are
    (:func:`draw_segment`): each returns to the rest
    pose at its end. After the last segment the pose stays at rest.

    Attributes:
        offset: u_0 (6,), the rest pose [m, rad].
        segments: ({"kind", "amplitude" (6,), "period" [s]}, …) in time order.
    """

    def __init__(self, offset, segments):
        self.offset = np.asarray(offset, float)
        self.segments = [dict(s) for s in segments]
        self._starts = np.cumsum([0.0] + [s["period"] for s in self.segments])

    @property
    def duration(self) -> float:
        """Time the segments take [s]."""
        return float(self._starts[-1])

    def __call__(self, t: float):
        """(u, u̇, ü), each (6,), at time t [s]."""
        k = int(np.searchsorted(self._starts, t, side="right")) - 1
        if k < 0 or k >= len(self.segments):
            return self.offset.copy(), np.zeros(6), np.zeros(6)
        segment = self.segments[k]
        du, du_dot, du_ddot = segment_offset(segment["kind"], segment["amplitude"], segment["period"], t - self._starts[k])
        return self.offset + du, du_dot, du_ddot


@TemplateSystem.define("ObjectTrajectorySource_", T_list=SCALARS)
def ObjectTrajectorySource_(T):
    class Impl(LeafSystem_[T]):
        """Desired object motion from any reference u(t), one Python evaluation per time.

        Output ports (:data:`PORTS`, :data:`REFERENCE`):
            object_pose_desired: u = (p_WO [m], roll-pitch-yaw [rad]), (6,).
            object_pose_rate_desired: u̇ [m/s, rad/s], (6,).
            object_pose_acceleration_desired: ü [m/s², rad/s²], (6,).
            object_reference: (u, u̇, ü), (18,).
        """

        def _construct(self, reference, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._reference = reference
            # One evaluation of the reference per time serves all three ports.
            self._motion = self.DeclareCacheEntry(
                "desired_motion",
                ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_motion),
                {self.time_ticket()},
            )
            for i, name in enumerate(PORTS):
                self.DeclareVectorOutputPort(name, 6, self._output(i), {self._motion.ticket()})
            self.DeclareVectorOutputPort(
                REFERENCE, 18, lambda context, output: output.SetFromVector(self._motion.Eval(context)), {self._motion.ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._reference, converter=converter)

        def evaluate(self, t: float):
            """(u, u̇, ü), each (6,) float, at time t [s]."""
            return tuple(np.asarray(part, float) for part in self._reference(t))

        def _calc_motion(self, context, value):
            stacked = np.concatenate(self.evaluate(values_of(context.get_time())))
            value.set_value(stacked if T is float else as_scalar(stacked, T))

        def _output(self, i):
            def calc(context, output: BasicVector_[T]):
                output.SetFromVector(self._motion.Eval(context)[6 * i : 6 * i + 6])

            return calc

    return Impl


ObjectTrajectorySource = ObjectTrajectorySource_[None]


def sinusoid_source(reference: SinusoidReference) -> Diagram:
    """The sinusoid in Drake's C++ systems: ``Sine`` (a sin(ωt + φ) and its derivatives) plus u_0.

    Same output ports and values as ``ObjectTrajectorySource(reference)`` (:data:`PORTS`,
    :data:`REFERENCE`), with no Python call per step; converts to AutoDiffXd like the rest of the loop.
    """
    builder = DiagramBuilder()
    sine = builder.AddNamedSystem(
        "sine", Sine(np.asarray(reference.amplitude, float), np.full(6, reference.frequency), np.full(6, reference.phase), True)
    )
    rest = builder.AddNamedSystem("rest_pose", ConstantVectorSource(np.asarray(reference.offset, float)))
    pose = builder.AddNamedSystem("pose", Adder(2, 6))
    builder.Connect(rest.get_output_port(), pose.get_input_port(0))
    builder.Connect(sine.get_output_port(0), pose.get_input_port(1))
    stacked = builder.AddNamedSystem("stacked", Multiplexer([6, 6, 6]))
    for i, port in enumerate((pose.get_output_port(), sine.get_output_port(1), sine.get_output_port(2))):
        builder.ExportOutput(port, PORTS[i])
        builder.Connect(port, stacked.get_input_port(i))
    builder.ExportOutput(stacked.get_output_port(), REFERENCE)
    return builder.Build()


def trajectory_source(reference):
    """The source system of a reference: C++ for a :class:`SinusoidReference`, else an ObjectTrajectorySource."""
    return sinusoid_source(reference) if isinstance(reference, SinusoidReference) else ObjectTrajectorySource(reference)
