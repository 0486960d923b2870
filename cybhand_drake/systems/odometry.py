"""The object's pose from the joints through a learned forward map: a measurement the object-state filter can fuse.

The filter's own kinematic measurement is each fingertip's contact distance through the
controller model's kinematics (:mod:`cybhand_drake.estimation`), so with the camera
lost its estimate is only as right as that model. Under ``sensing.filter_kinematics:
network`` it fuses instead what :class:`JointOdometry` gives: the pose that the network's
forward map carries the object to from the joint readings,

    u_k = u_{k−1} ⊕ ½ (N(Θ_k)⁺ + N(Θ_{k−1})⁺) (Θ_k − Θ_{k−1}),    u_0 the planned grasp's pose,

Θ_0 the encoders' first reading (at the start, as a hand would latch it),

with N(Θ) (n × 6) the network's inverse Jacobian κ_h⁻¹Gᵀ, N⁺ its least-squares inverse
(the object's displacement (Δp [m], Δr [rad], Δr a rotation vector in W) that a joint
displacement implies when no contact slips), and ⊕ p + Δp, exp([Δr]×) R. The
increments telescope: a reading's noise enters the pose once, as N⁺ times that reading's
noise, and the first reading's stays in every pose after it, as a constant offset; a
constant encoder zero offset cancels. (The filter takes the joints' pose as starting
with no offset: given the first reading's noise as the offset's prior, σ² N⁺N⁺ᵀ, the
camera's first second pulled the offset by the map's error over that second's motion,
and with the camera lost on `miscalibrated_occluded` the fine-tuned network's RMS
position error rose from 0.10 to 0.18 mm.)
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, OutputPort

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.grasp_math import quaternion_product, small_rotation_quaternion
from cybhand_drake.hand import HandModel
from cybhand_drake.network import Network
from cybhand_drake.systems.neural import load_mapper_network

__all__ = ["JOINT_POSE_SIZE", "JointOdometry", "add_joint_odometry"]

#: Size of the ``joint_pose`` output: the pose (w x y z, p [m]), then N⁺N⁺ᵀ (6 × 6, row-major).
JOINT_POSE_SIZE = 43
#: (Δp, Δr) → (Δr, Δp): N's column order to the filter's error order (rotation first).
_ROTATION_FIRST = np.r_[3:6, 0:3]


class JointOdometry(LeafSystem):
    """The object's pose integrated from the joint readings through a network's forward map N(Θ)⁺ (float only).

    Args:
        hand: the controller's float HandModel (the plant state's layout).
        network: a network of the "joint" features (N a function of the joint angles
            alone) mapping to the hand's n joints.
        period: the control period h [s]: the readings' and the pose's update.

    Input port ``joint_angles`` (n) [rad]: the encoders' readings.

    Output port ``joint_pose`` (:data:`JOINT_POSE_SIZE`): the pose now (quaternion w x y
    z of R_WO, p_WO [m]), the last update's pose carried by the increment from its
    readings to the readings now; then N⁺N⁺ᵀ at the readings now (6 × 6 row-major, in
    the filter's error order: rows (r, p) [1, m/rad; m/rad, m²/rad²]): the gain of the
    readings' noise on the pose.

    Discrete state: the pose at the last update (7), the readings it was taken at (n),
    and 1 once they are readings (0 at the start, before the first update latches the
    first: the pose then stays the planned grasp's). Latched, not taken from the plant:
    what an encoder reads at the start beyond its zero offset (its periodic error, a
    compliant joint's lag) is no motion. Taken from the plant, it entered the first
    increment as one, 108 µm on `unmodelled`.

    Raises:
        ConfigError: a network of other features, or for another number of joints.
    """

    def __init__(self, hand: HandModel, network: Network, period: float):
        super().__init__()
        if network.features != "joint":
            raise ConfigError(f"sensing.filter_kinematics network needs a network of the 'joint' features (N of Θ alone), "
                              f"not {network.features!r}")  # fmt: skip
        if network.joints != hand.n:
            raise ConfigError(f"the network maps to {network.joints} joints; hand {hand.description.name!r} has {hand.n}")
        self._hand, self._n = hand, hand.n
        self._motion = network.compiled_mapper_motion()
        self._x = np.zeros(hand.nq + hand.nv)
        self._x[hand.object_quaternion_q[0]] = 1.0
        self._angles = self.DeclareVectorInputPort("joint_angles", hand.n)
        self._state = self.DeclareDiscreteState(7 + hand.n + 1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("joint_pose", JOINT_POSE_SIZE, self._calc, {self.xd_ticket(), self._angles.ticket()})

    def _inverse(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """(N⁺ (6, n), N⁺N⁺ᵀ (6, 6)) at readings theta, rows (p, r)."""
        self._x[self._hand.hand_q] = theta
        N = self._motion(self._x)[0][: 6 * self._n].reshape(self._n, 6)  # columns (v, ω)
        sigma = np.linalg.inv(N.T @ N)
        return sigma @ N.T, sigma

    def _pose_now(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(pose (7,), Σ (6, 6)) at the readings now.

        The increment takes the mean of N⁺ at the two readings (the trapezoid rule): N⁺ at
        the new reading alone correlates with that reading's noise, and the product's
        mean, N⁺'s slope times the noise's variance, would walk the pose off at every
        step (0.15 mm/s along z at 2 mrad of encoder noise, with the true hand's map).
        """
        state = context.get_discrete_state(self._state).CopyToVector()
        theta = self._angles.Eval(context)
        last = state[7:-1] if state[-1] else theta  # (no reading latched yet: no increment)
        inverse, sigma = self._inverse(theta)
        step = 0.5 * (inverse + self._inverse(last)[0]) @ (theta - last)  # (Δp, Δr)
        q = quaternion_product(small_rotation_quaternion(step[3:]), state[0:4])
        return np.r_[q / np.linalg.norm(q), state[4:7] + step[:3]], sigma

    def _calc(self, context, output: BasicVector) -> None:
        pose, sigma = self._pose_now(context)
        output.SetFromVector(np.r_[pose, sigma[np.ix_(_ROTATION_FIRST, _ROTATION_FIRST)].ravel()])

    def _update(self, context, discrete_state) -> None:
        # The output now (cached: the filter read it at this step) is the pose the next increment starts from.
        pose = self.get_output_port().Eval(context)[:7]
        discrete_state.set_value(self._state, np.r_[pose, self._angles.Eval(context), 1.0])

    def set_initial_state(self, context, x) -> None:
        """At the object's pose in plant state x, no reading latched."""
        hand, x = self._hand, np.asarray(x, float)
        pose = np.r_[x[hand.object_quaternion_q], x[hand.object_position_q]]
        context.SetDiscreteState(self._state, np.r_[pose, np.zeros(hand.n + 1)])


def add_joint_odometry(builder: DiagramBuilder, config: ScenarioConfig, hand: HandModel, angles: OutputPort,
                       estimator: LeafSystem) -> JointOdometry:  # fmt: skip
    """Add the JointOdometry of the scenario's network (its ``checkpoint``, or the hand's shipped one) before the filter.

    Args:
        builder: the loop's DiagramBuilder; config: the scenario; hand: the controller's HandModel.
        angles: the output port of the encoders' readings (n) [rad].
        estimator: the ObjectStateFilter, built with ``joint_pose``.

    Raises:
        ConfigError: an unreadable checkpoint, or one of another hand or features.
    """
    network = load_mapper_network(config.checkpoint, config.grasp)
    odometry = builder.AddNamedSystem("joint_odometry", JointOdometry(hand, network, config.control_period))
    builder.Connect(angles, odometry.get_input_port())
    builder.Connect(odometry.get_output_port(), estimator.GetInputPort("joint_pose"))
    return odometry
