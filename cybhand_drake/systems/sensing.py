"""What the controller sees of the hand and the object: encoders and a camera.

With every sensing setting at its default the controller reads the plant's state
itself and none of these systems is in the loop. Otherwise
:func:`cybhand_drake.diagram.build_closed_loop` assembles the state the controller and
the mapper read, in the plant's own layout (q_h, quaternion, p_WO, Θ̇_h, ω_WO, v_WO),
from these parts:

- :class:`JointEncoders`: Θ_h + zero offset + white noise, rounded to the encoder
  step; the joint rates as the encoder readings' finite differences through a
  first-order low-pass filter (or the true rates);
- :class:`ObjectPoseCamera`: the object's pose sampled at the camera's frame rate with
  position and rotation noise, delivered ``camera_latency_s`` late and held; its twist
  from consecutive delivered frames through the same low-pass filter;
- the true object pose and twist, or the true joint rates, where no sensor is
  configured, selected from the plant's state by C++ gains.

Each is sampled at the control period (the camera at its frame period) and updated
by one periodic event. Noise comes from Drake's ``RandomSource`` (unit Gaussian, C++)
on an input port, seeded per run (:func:`cybhand_drake.simulation.simulate`), and is
left out when a loop is built for linearisation, as is the encoders' rounding (whose
derivative is zero almost everywhere). Both systems exist in float and AutoDiffXd.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.primitives import Adder, MatrixGain, Multiplexer, RandomSource
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.grasp_math import cross, quaternion_error, skew, solve
from cybhand_drake.hand import quaternion_to_rotation
from cybhand_drake.systems._scalar import SCALARS, as_scalar, elements

__all__ = [
    "JointEncoders",
    "JointEncoders_",
    "ObjectPoseCamera",
    "ObjectPoseCamera_",
    "FingertipPoseEstimator",
    "FingertipPoseEstimator_",
    "add_force_noise",
    "add_sensing",
    "draw_joint_offsets",
    "filter_pole",
]


def filter_pole(cutoff_hz: float, period: float) -> float:
    """a = exp(−2π f h): the pole of a first-order low-pass of cut-off f [Hz] sampled every h [s] (0 for f = 0)."""
    return math.exp(-2 * math.pi * cutoff_hz * period) if cutoff_hz > 0 else 0.0


@TemplateSystem.define("JointEncoders_", T_list=SCALARS)
def JointEncoders_(T):
    class Impl(LeafSystem_[T]):
        """Joint encoders and the joint-rate estimate from their readings.

        Args:
            nq, nv: plant positions and velocities; the hand's 12 joints are the first of each.
            period: sampling period h [s] (the control period).
            offsets: (12,) zero offsets [rad]: the encoders read Θ + offset.
            noise: σ of the reading noise [rad]; > 0 declares the ``noise`` input.
            resolution: encoder step [rad] (readings rounded to it, in float); 0: none.
            filter_hz: cut-off f of the rate filter [Hz]; 0: the true rates are passed on.

        Input ports: ``plant_state`` (nq + nv); ``noise`` (12, unit Gaussian) if noise > 0.
        Output ports: ``joint_angles`` (12) [rad], ``joint_rates`` (12) [rad/s].

        The reading at a sample is the output itself (no delay); the rate is
        r_k = a r_{k−1} + (1 − a)(θ_k − θ_{k−1}) / h with a = exp(−2π f h). Discrete
        state: the last reading θ_{k−1} (12), then r_{k−1} (12);
        :meth:`set_initial_state` starts the filter at rest on the first reading.
        """

        def _construct(self, nq, nv, period, offsets, noise=0.0, resolution=0.0, filter_hz=0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._args = (nq, nv, period, offsets, noise, resolution, filter_hz)
            self._nq = nq
            self._period = period
            self._offsets = np.asarray(offsets, float)
            self._noise, self._resolution = noise, resolution
            self._pole = filter_pole(filter_hz, period)
            self._filtered = filter_hz > 0
            self._state_port = self.DeclareVectorInputPort("plant_state", nq + nv)
            self._noise_port = self.DeclareVectorInputPort("noise", 12) if noise > 0 else None
            self._memory = self.DeclareDiscreteState(24)  # θ_{k−1}, r_{k−1}
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            inputs = {self._state_port.ticket()} | ({self._noise_port.ticket()} if noise > 0 else set())
            self.DeclareVectorOutputPort("joint_angles", 12, self._calc_angles, inputs)
            self.DeclareVectorOutputPort("joint_rates", 12, self._calc_rates, inputs | {self.xd_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def reading(self, context):
            """(12,) the encoders' reading now [rad]."""
            x = self._state_port.Eval(context)
            theta = x[:12] + self._offsets
            if self._noise_port is not None:
                theta = theta + self._noise * self._noise_port.Eval(context)
            if self._resolution > 0 and T is float:
                theta = np.round(theta / self._resolution) * self._resolution
            return theta

        def rates(self, context):
            """(12,) the joint-rate estimate now [rad/s]."""
            if not self._filtered:
                return self._state_port.Eval(context)[self._nq : self._nq + 12]
            memory = context.get_discrete_state(self._memory).CopyToVector()
            theta = self.reading(context)
            a = self._pole
            return a * memory[12:24] + ((1.0 - a) / self._period) * (theta - memory[:12])

        def _calc_angles(self, context, output: BasicVector_[T]):
            output.SetFromVector(as_scalar(self.reading(context), T))

        def _calc_rates(self, context, output: BasicVector_[T]):
            output.SetFromVector(as_scalar(self.rates(context), T))

        def _update(self, context, discrete_state):
            discrete_state.set_value(self._memory, np.concatenate([self.reading(context), self.rates(context)]))

        def set_initial_state(self, context, x) -> None:
            """Start at rest on the noise-free reading of plant state x (a context of this system)."""
            theta = np.asarray(x[:12], float) + self._offsets
            context.SetDiscreteState(self._memory, np.r_[theta, np.zeros(12)])

    return Impl


JointEncoders = JointEncoders_[None]


def _quaternion_product(a, b):
    """a ⊗ b of (w, x, y, z) quaternions, on Python scalars (float or AutoDiffXd)."""
    aw, ax, ay, az = elements(a)
    bw, bx, by, bz = elements(b)
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _rotation_quaternion(theta) -> np.ndarray:
    """The unit quaternion of the rotation vector θ (3,) [rad] (float)."""
    angle = float(np.linalg.norm(theta))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * np.asarray(theta, float))])
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) / angle * np.asarray(theta, float))])


@TemplateSystem.define("ObjectPoseCamera_", T_list=SCALARS)
def ObjectPoseCamera_(T):
    class Impl(LeafSystem_[T]):
        """A camera that tracks the object: noisy poses, sampled, delivered late, and a twist from them.

        Args:
            nq: plant positions; quaternion_q, position_q: (4,), (3,) the object's pose in q.
            frame_period: T_c [s] between frames.
            latency_frames: n: a frame is delivered n T_c after it is taken, then held
                for a frame (the controller uses it from its first update after that).
            position_noise: σ_p [m]; rotation_noise: σ_r [rad] per axis of a rotation
                vector applied to the true attitude; either > 0 declares the ``noise``
                input (6, unit Gaussian: position, then rotation).
            filter_hz: cut-off of the twist's first-order low-pass [Hz]; 0: raw
                differences of consecutive frames.

        Input ports: ``plant_state``; ``noise`` (6) when there is noise;
        ``reference_pose`` (7) when ``with_reference``: another estimate of the pose,
        recorded with each frame and delivered with it (for :class:`FingertipPoseEstimator`).
        Output ports: ``object_pose`` (7: quaternion w x y z, p_WO [m]), the delivered
        frame; ``object_twist`` (6: ω_WO [rad/s], v_WO [m/s], the plant's velocity order);
        ``reference_pose_then`` (7) with a reference: its value when the frame was taken.

        Discrete state: the last n + 1 frames (7 each, oldest first), then the twist
        estimate (6), then with a reference its n + 1 values;
        :meth:`set_initial_state` fills the buffers with the initial pose at rest.
        """

        def _construct(self, nq, quaternion_q, position_q, frame_period, latency_frames, position_noise=0.0,
                       rotation_noise=0.0, filter_hz=0.0, with_reference=False, converter=None):  # fmt: skip
            LeafSystem_[T].__init__(self, converter)
            self._args = (nq, quaternion_q, position_q, frame_period, latency_frames, position_noise, rotation_noise,
                          filter_hz, with_reference)  # fmt: skip
            self._pose_q = np.r_[np.asarray(quaternion_q), np.asarray(position_q)]
            self._period = frame_period
            self._frames = latency_frames + 1
            self._sigma = (position_noise, rotation_noise)
            self._pole = filter_pole(filter_hz, frame_period)
            self._state_port = self.DeclareVectorInputPort("plant_state", nq + 18)
            noisy = position_noise > 0 or rotation_noise > 0
            self._noise_port = self.DeclareVectorInputPort("noise", 6) if noisy else None
            self._reference_port = self.DeclareVectorInputPort("reference_pose", 7) if with_reference else None
            self._memory = self.DeclareDiscreteState(7 * self._frames * (2 if with_reference else 1) + 6)
            self.DeclarePeriodicDiscreteUpdateEvent(frame_period, 0.0, self._update)
            self.DeclareVectorOutputPort("object_pose", 7, self._calc_pose, {self.xd_ticket()})
            self.DeclareVectorOutputPort("object_twist", 6, self._calc_twist, {self.xd_ticket()})
            if with_reference:
                self.DeclareVectorOutputPort("reference_pose_then", 7, self._calc_reference, {self.xd_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _frame(self, context):
            """(7,) the frame the camera takes now: the true pose with noise."""
            pose = self._state_port.Eval(context)[self._pose_q]
            if self._noise_port is None:
                return pose
            n = self._noise_port.Eval(context)
            quaternion = _quaternion_product(_rotation_quaternion(self._sigma[1] * n[3:]), pose[:4])
            return np.r_[quaternion / np.linalg.norm(quaternion), pose[4:] + self._sigma[0] * n[:3]]

        def _calc_pose(self, context, output: BasicVector_[T]):
            output.SetFromVector(context.get_discrete_state(self._memory).CopyToVector()[:7])

        def _calc_reference(self, context, output: BasicVector_[T]):
            k = 7 * self._frames + 6
            output.SetFromVector(context.get_discrete_state(self._memory).CopyToVector()[k : k + 7])

        def _calc_twist(self, context, output: BasicVector_[T]):
            memory = context.get_discrete_state(self._memory).CopyToVector()
            output.SetFromVector(memory[7 * self._frames : 7 * self._frames + 6])

        def _update(self, context, discrete_state):
            memory = context.get_discrete_state(self._memory).CopyToVector()
            frame = as_scalar(self._frame(context), T)
            k = 7 * self._frames
            frames = np.concatenate([memory[7:k], frame])
            old, delivered = memory[:7], frames[:7]
            # The twist of the delivered frames: the rotation vector of R_new R_oldᵀ and the
            # displacement, per frame period, through the low-pass filter.
            omega = quaternion_error(delivered[:4], old[:4]) / self._period
            velocity = (delivered[4:] - old[4:]) / self._period
            a = self._pole
            twist = a * memory[k : k + 6] + (1.0 - a) * np.concatenate([omega, velocity])
            new = [frames, twist]
            if self._reference_port is not None:
                new += [memory[k + 13 :], self._reference_port.Eval(context)]
            discrete_state.set_value(self._memory, np.concatenate(new))

        def set_initial_state(self, context, x) -> None:
            """Frames of the object at rest at its pose in plant state x (a context of this system)."""
            pose = np.asarray(x, float)[self._pose_q]
            references = [np.tile(pose, self._frames)] if self._reference_port is not None else []
            context.SetDiscreteState(self._memory, np.concatenate([np.tile(pose, self._frames), np.zeros(6), *references]))

    return Impl


ObjectPoseCamera = ObjectPoseCamera_[None]


#: Stream of the scenario seed that encoder offsets are drawn from (link lengths: 1).
JOINT_OFFSET_STREAM = 2


def draw_joint_offsets(uncertainty, seed: int) -> np.ndarray:
    """(12,) the encoders' zero offsets of a run, N(0, σ²) with σ = ``joint_offset_error`` [rad]."""
    sigma = uncertainty.joint_offset_error
    if sigma == 0:
        return np.zeros(12)
    return np.random.default_rng([seed, JOINT_OFFSET_STREAM]).normal(0.0, sigma, 12)


def _unit_noise(builder, name: str, size: int, period: float):
    """A C++ source of unit Gaussian noise, a new sample every ``period`` [s]."""
    return builder.AddNamedSystem(name, RandomSource(RandomDistribution.kGaussian, size, period)).get_output_port()


def _select(builder, name: str, state, rows) -> object:
    """A C++ gain picking ``rows`` of the plant's state output."""
    selector = np.zeros((len(rows), state.size()))
    selector[np.arange(len(rows)), rows] = 1.0
    gain = builder.AddNamedSystem(name, MatrixGain(selector))
    builder.Connect(state, gain.get_input_port())
    return gain.get_output_port()


def add_sensing(builder, config, plant, hand, grasp, offsets, noise: bool = True):
    """Add the scenario's sensors between ``plant`` and the controller; return the port of what it sees.

    Args:
        config: the scenario (its ``sensing`` section, the control period).
        hand: the controller's HandModel (the plant's state layout); grasp: the planned grasp.
        offsets: (12,) encoder zero offsets [rad] (:func:`draw_joint_offsets`).
        noise: add the noise sources (False for linearisation).

    Returns:
        an output port in the plant's state layout (nq + nv): the plant's own state
        port when every sensor is ideal, else a Multiplexer of the sensors' outputs.
    """
    sensing = config.sensing
    state = plant.get_state_output_port()
    encoders = sensing.encoders or np.any(offsets != 0)
    if not encoders and sensing.object_pose_source == "true":
        return state
    nq, nv = hand.nq, hand.nv
    period = config.control_period
    pose_q = np.r_[hand.object_quaternion_q, hand.object_position_q]
    twist_v = nq + np.r_[hand.object_angular_v, hand.object_linear_v]
    if encoders:
        sigma = sensing.joint_angle_noise if noise else 0.0
        system = builder.AddNamedSystem("joint_encoders", JointEncoders(
            nq, nv, period, offsets, sigma, sensing.joint_angle_resolution, sensing.velocity_filter_hz))  # fmt: skip
        builder.Connect(state, system.GetInputPort("plant_state"))
        if sigma > 0:
            builder.Connect(_unit_noise(builder, "encoder_noise", 12, period), system.GetInputPort("noise"))
        angles, rates = system.GetOutputPort("joint_angles"), system.GetOutputPort("joint_rates")
    else:
        angles = _select(builder, "true_joint_angles", state, hand.hand_q)
        rates = _select(builder, "true_joint_rates", state, nq + hand.hand_v)
    if sensing.object_pose_source in ("camera", "fingertips"):
        fusion = sensing.camera_fusion_hz if sensing.object_pose_source == "camera" else 0.0
        estimator = builder.AddNamedSystem("fingertip_pose", FingertipPoseEstimator(hand, grasp, period, fusion))
        builder.Connect(angles, estimator.GetInputPort("joint_angles"))
        builder.Connect(rates, estimator.GetInputPort("joint_rates"))
        pose, twist = estimator.GetOutputPort("object_pose"), estimator.GetOutputPort("object_twist")
    if sensing.object_pose_source == "camera":
        frame = 1.0 / sensing.camera_rate_hz
        latency = round(sensing.camera_latency_s / frame)
        p_sigma, r_sigma = (sensing.camera_position_noise, sensing.camera_orientation_noise) if noise else (0.0, 0.0)
        camera = builder.AddNamedSystem("camera", ObjectPoseCamera(
            nq, hand.object_quaternion_q, hand.object_position_q, frame, latency, p_sigma, r_sigma,
            sensing.velocity_filter_hz, with_reference=True))  # fmt: skip
        builder.Connect(state, camera.GetInputPort("plant_state"))
        builder.Connect(estimator.GetOutputPort("kinematic_pose"), camera.GetInputPort("reference_pose"))
        builder.Connect(camera.GetOutputPort("object_pose"), estimator.GetInputPort("camera_pose"))
        builder.Connect(camera.GetOutputPort("reference_pose_then"), estimator.GetInputPort("kinematic_pose_then"))
        if p_sigma > 0 or r_sigma > 0:
            builder.Connect(_unit_noise(builder, "camera_noise", 6, frame), camera.GetInputPort("noise"))
    elif sensing.object_pose_source == "true":
        pose = _select(builder, "true_object_pose", state, pose_q)
        twist = _select(builder, "true_object_twist", state, twist_v)
    view = builder.AddNamedSystem("measured_state", Multiplexer([12, 7, 12, 6]))
    for i, port in enumerate((angles, pose, rates, twist)):
        builder.Connect(port, view.get_input_port(i))
    return view.get_output_port()


def add_force_noise(builder, config, hand, grasp, contact_torque, noise: bool = True):
    """Add the fingertip force sensors' noise to the measured contact torques; return the port the controller reads.

    The controller reads forces as φ_m = −κ⁻ᵀτ_c, so noise ν (12, σ = ``force_noise`` N
    per component, one sample per control period) on the forces is added to τ_c as
    −κ₀ᵀν with κ₀ the finger Jacobians of the planned grasp: exactly σ at the grasp,
    within the Jacobians' change over the motion elsewhere.
    """
    sigma = config.sensing.force_noise
    if sigma == 0 or not noise:
        return contact_torque
    x0 = np.r_[grasp.q, np.zeros(hand.nv)]
    kappa = hand.kinematics(x0).kappa
    gain = np.zeros((12, 12))
    for i in range(4):
        gain[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = -sigma * kappa[i].T
    scaled = builder.AddNamedSystem("force_noise_gain", MatrixGain(gain))
    builder.Connect(_unit_noise(builder, "force_noise", 12, config.control_period), scaled.get_input_port())
    adder = builder.AddNamedSystem("force_noise_adder", Adder(2, 12))
    builder.Connect(contact_torque, adder.get_input_port(0))
    builder.Connect(scaled.get_output_port(), adder.get_input_port(1))
    return adder.get_output_port()


@TemplateSystem.define("FingertipPoseEstimator_", T_list=SCALARS)
def FingertipPoseEstimator_(T):
    class Impl(LeafSystem_[T]):
        """The object's pose and twist from the measured joint angles and the nominal kinematics.

        A hand without a camera estimates the object from where its fingertips are:
        the four sphere centres S_i from the measured Θ by the model plant, fitted to
        their places p_OS_i in the object at the planned grasp (a rigid grasp: rolling
        shows as error). With the centroid S̄ and c_O = mean p_OS_i,
        p_WO = S̄ − R c_O and, for the rotation δθ from the grasp's attitude R_0, the
        least-squares small-angle fit (Σ [d_i]×ᵀ[d_i]×) δθ = −Σ [d_i]×ᵀ r_i with
        d_i = R_0 (p_OS_i − c_O) and r_i = S_i − S̄ − d_i. The twist is the least-squares
        rigid motion of the tip velocities κ_S,i Θ̇_i.

        With a camera (``fusion_hz`` > 0) the estimate is a complementary filter: the
        kinematic estimate carries the fast motion, free of the camera's latency, and
        the camera corrects its slow errors (link lengths, encoder offsets, rolling).
        Each delivered frame is compared with the kinematic estimate of when it was
        taken, and the offset (position, rotation vector) passes through a first-order
        low-pass of cut-off ``fusion_hz`` that updates at every control period.

        Args:
            hand: the controller's float HandModel; grasp: the planned grasp.
            period: the control period [s]; fusion_hz: the camera correction's cut-off [Hz]
                (0: no camera).

        Input ports: ``joint_angles`` (12), ``joint_rates`` (12); with a camera also
        ``camera_pose`` (7) and ``kinematic_pose_then`` (7) of :class:`ObjectPoseCamera`.
        Output ports: ``object_pose`` (7: quaternion, p_WO), ``object_twist`` (6: ω_WO,
        v_WO), and ``kinematic_pose`` (7), the estimate before the camera's correction.
        Discrete state: the correction (6: position [m], rotation vector [rad]).
        """

        def _construct(self, hand, grasp, period, fusion_hz=0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._args = (hand, grasp, period, fusion_hz)
            self._hand = hand.converted(T)
            self._context = self._hand.plant.CreateDefaultContext()
            self._q = as_scalar(grasp.q, T)
            self._p_TipS = hand.geometry.p_TipS.reshape(3, 1)
            R0 = grasp.X_WO.rotation().matrix()
            self._q0 = grasp.X_WO.rotation().ToQuaternion().wxyz()
            self._c_O = grasp.p_OS.mean(axis=0)
            self._d = (R0 @ (grasp.p_OS - self._c_O).T).T
            self._normal = sum(skew(d).T @ skew(d) for d in self._d)
            self._pole = filter_pole(fusion_hz, period)
            self._fused = fusion_hz > 0
            self._angles = self.DeclareVectorInputPort("joint_angles", 12)
            self._rates = self.DeclareVectorInputPort("joint_rates", 12)
            if self._fused:
                self._camera = self.DeclareVectorInputPort("camera_pose", 7)
                self._then = self.DeclareVectorInputPort("kinematic_pose_then", 7)
                self._correction = self.DeclareDiscreteState(6)
                self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            self.DeclareVectorOutputPort("kinematic_pose", 7, self._calc_kinematic, {self._angles.ticket()})
            tickets = {self._angles.ticket()} | ({self.xd_ticket(), self._camera.ticket()} if self._fused else set())
            self.DeclareVectorOutputPort("object_pose", 7, self._calc_pose, tickets)
            self.DeclareVectorOutputPort(
                "object_twist", 6, self._calc_twist, {self._angles.ticket(), self._rates.ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _tips(self, theta):
            """(S (4, 3) sphere centres in W, κ_S (4, 3, 3) their Jacobians) at joint angles θ."""
            hand, plant, context = self._hand, self._hand.plant, self._context
            q = self._q.copy()
            q[hand.hand_q] = theta
            plant.SetPositions(context, q)
            world = hand.world_frame
            S = np.array([plant.CalcPointsPositions(context, f, self._p_TipS, world)[:, 0] for f in hand.tip_frames])
            return S, hand.finger_jacobians(context, np.tile(hand.geometry.p_TipS, (4, 1)))

        def _kinematic(self, theta):
            S, kappa = self._tips(theta)
            centroid = S.mean(axis=0)
            r = S - centroid - self._d
            rhs = -sum(skew(d).T @ ri for d, ri in zip(self._d, r))
            dtheta = solve(self._normal, rhs)
            quaternion = _quaternion_product(np.concatenate([[1.0 + 0.0 * dtheta[0]], 0.5 * dtheta]), self._q0)
            quaternion = quaternion / np.sqrt(quaternion @ quaternion)
            R = quaternion_to_rotation(quaternion)
            return np.concatenate([quaternion, centroid - R @ self._c_O]), S, kappa

        def _calc_kinematic(self, context, output: BasicVector_[T]):
            output.SetFromVector(as_scalar(self._kinematic(self._angles.Eval(context))[0], T))

        def _corrected(self, context, pose):
            if not self._fused:
                return pose
            c = context.get_discrete_state(self._correction).CopyToVector()
            quaternion = _quaternion_product(np.concatenate([[1.0 + 0.0 * c[3]], 0.5 * c[3:]]), pose[:4])
            return np.concatenate([quaternion / np.sqrt(quaternion @ quaternion), pose[4:] + c[:3]])

        def _calc_pose(self, context, output: BasicVector_[T]):
            pose = self._kinematic(self._angles.Eval(context))[0]
            output.SetFromVector(as_scalar(self._corrected(context, pose), T))

        def _calc_twist(self, context, output: BasicVector_[T]):
            pose, S, kappa = self._kinematic(self._angles.Eval(context))
            rates = self._rates.Eval(context)
            v_S = np.array([kappa[i] @ rates[3 * i : 3 * i + 3] for i in range(4)])
            e = S - S.mean(axis=0)
            u = v_S - v_S.mean(axis=0)
            normal = sum(skew(ei).T @ skew(ei) for ei in e)
            omega = solve(normal, -sum(skew(ei).T @ ui for ei, ui in zip(e, u)))
            velocity = v_S.mean(axis=0) - cross(omega, S.mean(axis=0) - pose[4:])
            output.SetFromVector(as_scalar(np.concatenate([omega, velocity]), T))

        def _update(self, context, discrete_state):
            c = context.get_discrete_state(self._correction).CopyToVector()
            camera, then = self._camera.Eval(context), self._then.Eval(context)
            offset = np.concatenate([camera[4:] - then[4:], quaternion_error(camera[:4], then[:4])])
            a = self._pole
            discrete_state.set_value(self._correction, a * c + (1.0 - a) * offset)

        def set_initial_state(self, context, x) -> None:
            """No correction at the start: the camera and the kinematics agree on the planned grasp."""
            if self._fused:
                context.SetDiscreteState(self._correction, np.zeros(6))

    return Impl


FingertipPoseEstimator = FingertipPoseEstimator_[None]
