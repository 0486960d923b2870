"""The object trajectory source: desired pose, twist and acceleration of the object.

Orientation is represented by Drake's roll-pitch-yaw angles (the paper's
u = (p_x, p_y, p_z, p_θ, p_φ, p_ψ)): R_WO = R_z(yaw) R_y(pitch) R_x(roll). The twist
and acceleration ports carry the world-frame angular velocity ω_WO and acceleration
α_WO obtained from the angle rates exactly, not the angle rates themselves.

A reference is any callable t ↦ (u, u̇, ü) in those coordinates and their rates. It
may also have a method ``motion(t)`` that gives the three ports' values stacked (18,)
at once, as :class:`SinusoidReference` does in one compiled call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem
from pydrake.trajectories import Trajectory

from cybhand_drake.config import TrajectoryConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.systems._scalar import SCALARS, as_scalar, values_of

__all__ = ["SinusoidReference", "TrajectoryReference", "ObjectTrajectorySource", "ObjectTrajectorySource_", "rpy_to_angular"]


@njit(cache=True)
def rpy_to_angular(rpy, rpy_dot, rpy_ddot):
    """World-frame angular velocity and acceleration from roll-pitch-yaw rates.

    ω_W = E(rpy) rpẏ with E = [[cψ cθ, −sψ, 0], [sψ cθ, cψ, 0], [−sθ, 0, 1]] for
    rpy = (φ, θ, ψ), and α_W = E rpÿ + Ė rpẏ. Compiled (float only).

    Args:
        rpy, rpy_dot, rpy_ddot: (3,) angles [rad], rates [rad/s], accelerations [rad/s²].

    Returns:
        (ω_W (3,) [rad/s], α_W (3,) [rad/s²]).
    """
    p, y = rpy[1], rpy[2]
    rd, pd, yd = rpy_dot[0], rpy_dot[1], rpy_dot[2]
    rdd, pdd, ydd = rpy_ddot[0], rpy_ddot[1], rpy_ddot[2]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    # E and Ė written out row by row (Ė's last column is zero).
    omega = np.array([cy * cp * rd - sy * pd, sy * cp * rd + cy * pd, -sp * rd + yd])
    alpha = np.array(
        [
            cy * cp * rdd - sy * pdd + (-sy * yd * cp - cy * sp * pd) * rd - cy * yd * pd,
            sy * cp * rdd + cy * pdd + (cy * yd * cp - sy * sp * pd) * rd - sy * yd * pd,
            -sp * rdd + ydd - cp * pd * rd,
        ]
    )
    return omega, alpha


@njit(cache=True)
def _sinusoid(offset, amplitude, w, phase, t):
    """(3, 6): u, u̇, ü of u(t) = u_0 + a sin(w t + φ)."""
    s, c = np.sin(w * t + phase), np.cos(w * t + phase)
    out = np.empty((3, 6))
    out[0] = offset + s * amplitude
    out[1] = (c * w) * amplitude
    out[2] = (-s * w * w) * amplitude
    return out


@njit(cache=True)
def _sinusoid_motion(offset, amplitude, w, phase, t):
    u = _sinusoid(offset, amplitude, w, phase, t)
    return _desired_motion(u[0], u[1], u[2])


@njit(cache=True)
def _desired_motion(u, u_dot, u_ddot):
    """(pose, twist, acceleration) stacked (18,), the angular parts as ω_W and α_W."""
    omega, alpha = rpy_to_angular(u[3:], u_dot[3:], u_ddot[3:])
    out = np.empty(18)
    out[:6] = u
    out[6:9] = u_dot[:3]
    out[9:12] = omega
    out[12:15] = u_ddot[:3]
    out[15:] = alpha
    return out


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

    def __post_init__(self):
        # Made once: the source calls the reference at every step.
        arguments = (np.asarray(self.offset, float), np.asarray(self.amplitude, float), 2 * math.pi / self.period, self.phase)
        object.__setattr__(self, "_arguments", arguments)

    @classmethod
    def from_config(cls, config: TrajectoryConfig, offset) -> "SinusoidReference":
        """The configured sinusoid about the rest pose ``offset`` (6,)."""
        return cls(tuple(offset), tuple(config.amplitude), config.period, config.phase)

    def __call__(self, t: float):
        """(u, u̇, ü), each (6,), at time t [s]."""
        return tuple(_sinusoid(*self._arguments, t))

    def motion(self, t: float) -> np.ndarray:
        """(u, (v_WO, ω_WO), (a_WO, α_WO)) stacked (18,) at time t [s], in one compiled call."""
        return _sinusoid_motion(*self._arguments, t)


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


@TemplateSystem.define("ObjectTrajectorySource_", T_list=SCALARS)
def ObjectTrajectorySource_(T):
    class Impl(LeafSystem_[T]):
        """Desired object motion from a reference u(t).

        Output ports:
            object_pose_desired: (p_WO [m], roll-pitch-yaw [rad]), (6,).
            object_velocity_desired: (v_WO [m/s], ω_WO [rad/s]) in W, (6,).
            object_acceleration_desired: (a_WO [m/s²], α_WO [rad/s²]) in W, (6,).
        """

        def _construct(self, reference, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._reference = reference
            # A reference may give the stacked motion in one call (SinusoidReference.motion).
            self._motion_of = getattr(reference, "motion", None)
            # One evaluation of the reference per time serves all three ports.
            self._motion = self.DeclareCacheEntry(
                "desired_motion",
                ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_motion),
                {self.time_ticket()},
            )
            for i, name in enumerate(("object_pose_desired", "object_velocity_desired", "object_acceleration_desired")):
                self.DeclareVectorOutputPort(name, 6, self._output(i), {self._motion.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._reference, converter=converter)

        def evaluate(self, t: float):
            """(pose, twist, acceleration), each (6,) float, at time t [s]."""
            stacked = self._stacked(t)
            return stacked[:6], stacked[6:12], stacked[12:]

        def _stacked(self, t: float):
            if self._motion_of is not None:
                return self._motion_of(t)
            u, u_dot, u_ddot = self._reference(t)
            return _desired_motion(np.asarray(u, float), np.asarray(u_dot, float), np.asarray(u_ddot, float))

        def _calc_motion(self, context, value):
            stacked = self._stacked(values_of(context.get_time()))
            value.set_value(stacked if T is float else as_scalar(stacked, T))

        def _output(self, i):
            def calc(context, output: BasicVector_[T]):
                output.SetFromVector(self._motion.Eval(context)[6 * i : 6 * i + 6])

            return calc

    return Impl


ObjectTrajectorySource = ObjectTrajectorySource_[None]
