"""What the controller sees of the hand and the object: encoders, a camera, an estimator.

With every sensing setting at its default the controller reads the plant's state
itself and none of these systems is in the loop. Otherwise
:func:`cybhand_drake.diagram.build_closed_loop` assembles the state the controller and
the mapper read, in the plant's own layout (q_h, quaternion, p_WO, Θ̇_h, ω_WO, v_WO),
from these parts (:func:`add_sensing`):

- :class:`Encoders`: Θ_h + zero offset + white noise, rounded to the encoder step, less
  a calibration's identified offsets when the scenario has one; the
  joint rates as the readings' finite differences through a first-order low-pass
  (:func:`rate_filter`, C++), or the true rates;
- :class:`FingertipPoseEstimator`: the object's pose and twist from the measured joint
  motion, with :class:`ObjectPoseCamera`'s late, noisy frames correcting it when the
  scenario has a camera (pose source "camera" or "fingertips");
- or, for the pose source "filter", :class:`~cybhand_drake.systems.object_filter.ObjectStateFilter`:
  a Kalman filter of the object's state (and load) from the fingertips (or, with
  ``filter_kinematics: network``, :class:`~cybhand_drake.systems.odometry.JointOdometry`'s
  pose from a network), the rolling rates and the camera's frames;
- the true object pose and twist, or the true joint angles or rates, where no sensor is
  configured, selected from the plant's state by C++ gains.

The encoders' noise is sampled at the control period and the estimator updates at it;
the camera takes frames at its frame period. Noise is unit Gaussian, each sample a
function of the scenario's seed and its index (:class:`NoiseStream`), drawn inside the
sensor that reads it, or by :class:`SampledNoise` for the force sensors' (a C++ path);
it is left out when a loop is built for linearisation, as is the encoders' rounding
(whose derivative is zero almost everywhere). The sensing is few systems on purpose:
each system in the loop costs the framework's bookkeeping at every step. The Python
systems exist in float and AutoDiffXd.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pydrake.systems.framework import BasicVector_, DiagramBuilder, LeafSystem_, OutputPort
from pydrake.systems.primitives import Adder, Demultiplexer, LinearSystem, MatrixGain, Multiplexer
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.calibration_file import encoder_zero
from cybhand_drake.config import CAMERA_SOURCES
from cybhand_drake.grasp_math import quaternion_error, quaternion_product, small_rotation_quaternion
from cybhand_drake.kernels import estimator_motion, estimator_update
from cybhand_drake.scalar import SCALARS, as_scalar, values_of
from cybhand_drake.systems.lowpass import filter_pole
from cybhand_drake.systems.object_filter import ObjectStateFilter, filter_settings
from cybhand_drake.systems.odometry import add_joint_odometry

if TYPE_CHECKING:  # for the annotations only
    from pydrake.multibody.plant import MultibodyPlant

    from cybhand_drake.config import ScenarioConfig
    from cybhand_drake.grasp import Grasp
    from cybhand_drake.hand import HandModel

__all__ = [
    "Encoders", "Encoders_", "NoiseStream", "SampledNoise", "SampledNoise_", "NOISE_STREAMS",
    "rate_filter", "ObjectPoseCamera", "ObjectPoseCamera_", "FingertipPoseEstimator", "FingertipPoseEstimator_", "add_force_noise",
    "add_sensing", "draw_encoder_harmonics", "draw_joint_offsets", "periodic_error", "select_rows",
]


#: Streams of the scenario seed the sensors' noise is drawn from, by source (encoder offsets: 2).
NOISE_STREAMS = {"encoder_noise": 3, "camera_noise": 4, "force_noise": 5}


class NoiseStream:
    """Unit Gaussian samples k = 0, 1, … of (seed, stream): each a function of its index alone.

    Drawn a block of :data:`BLOCK` samples at a time with numpy's default generator
    seeded by (seed, stream, k // BLOCK), so that a system reading sample k needs no
    generator state in its context (no update event): every context at the same time
    reads the same sample, and same seed, same noise.
    """

    BLOCK = 1024

    def __init__(self, size: int, seed: int, stream: int):
        self.size, self.seed, self.stream = size, seed, stream
        self._blocks = {}

    def sample(self, k: int) -> np.ndarray:
        """Sample k (size,), float."""
        block, row = divmod(k, self.BLOCK)
        values = self._blocks.get(block)
        if values is None:
            if len(self._blocks) > 1:  # a run reads its blocks in order: keep the last two
                self._blocks.pop(min(self._blocks))
            rng = np.random.default_rng([self.seed, self.stream, block])
            values = self._blocks[block] = rng.standard_normal((self.BLOCK, self.size))
        return values[row]

    def at(self, t: float, period: float) -> np.ndarray:
        """The sample that holds at time t [s] for samples every ``period`` [s]: k = ⌊t / period⌋."""
        return self.sample(math.floor(t / period + 1e-6))  # the margin absorbs the rounding of t = k h


@TemplateSystem.define("Encoders_", T_list=SCALARS)
def Encoders_(T):
    class Impl(LeafSystem_[T]):
        """The hand's joint encoders: y = step · round((Θ_h + offset + e(Θ_h) + τ/k + σ n_k) / step) − zero.

        e_j(θ) = a₁ sin(θ + φ₁) + a₂ sin(2θ + φ₂) is encoder j's periodic error
        (:func:`draw_encoder_harmonics`); τ/k is a compliant joint's lag, the link behind
        the motor whose side the encoder reads, under the torque τ the motor applies. n_k
        is unit Gaussian noise, a new sample every control period (its stream of the
        scenario seed, :class:`NoiseStream`). In AutoDiffXd the reading has no noise (the
        rounding's describing gain is 1).

        Args:
            nx: size of the plant state.
            angles: (n,) indices of Θ_h in it.
            offsets: (n,) zero offsets [rad].
            sigma: noise σ [rad] (0: none).
            step: resolution [rad] (0: none).
            period: the noise's sample period [s].
            seed: the scenario seed.
            zero: (n,) what the controller takes off each reading, a calibration's identified offsets
                (:func:`~cybhand_drake.calibration_file.encoder_zero`) [rad].
            harmonics: (n, 4) each encoder's a₁ [rad], φ₁ [rad], a₂ [rad], φ₂ [rad]; None: none.
            stiffness: the joints' stiffness k [N m/rad]; 0: rigid, and no torque input.

        Input ports ``plant_state`` and, with a stiffness, ``joint_torque`` (n) [N m];
        output port ``angles`` (n) [rad].
        """

        def _construct(self, nx, angles, offsets, sigma, step, period, seed, zero, harmonics=None, stiffness=0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._args = (nx, angles, offsets, sigma, step, period, seed, zero, harmonics, stiffness)
            self._angles = np.asarray(angles)
            self._offsets = np.asarray(offsets, float)
            self._zero = np.asarray(zero, float)
            self._harmonics = None if harmonics is None else np.asarray(harmonics, float)
            n = len(self._angles)
            self._noise = NoiseStream(n, seed, NOISE_STREAMS["encoder_noise"]) if sigma > 0 else None
            self._input = self.DeclareVectorInputPort("plant_state", nx)
            prerequisites = {self._input.ticket()} | ({self.time_ticket()} if sigma > 0 else set())
            self._torque = None
            if stiffness > 0:
                self._torque = self.DeclareVectorInputPort("joint_torque", n)
                prerequisites.add(self._torque.ticket())
            self.DeclareVectorOutputPort("angles", n, self._calc, prerequisites)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _calc(self, context, output: BasicVector_[T]):
            _, _, _, sigma, step, period, _, _, _, stiffness = self._args
            theta = self._input.Eval(context)[self._angles]
            reading = theta + self._offsets
            if self._harmonics is not None:
                reading = reading + periodic_error(self._harmonics, theta)
            if self._torque is not None:
                reading = reading + self._torque.Eval(context) / stiffness
            if T is float:
                if self._noise is not None:
                    reading = reading + sigma * self._noise.at(context.get_time(), period)
                if step > 0:
                    reading = np.round(reading / step) * step
            output.SetFromVector(reading - self._zero)

    return Impl


Encoders = Encoders_[None]


def rate_filter(cutoff_hz: float, period: float, size: int) -> LinearSystem:
    """The joint-rate estimate from encoder readings θ_k, a discrete C++ LinearSystem of period h.

    r_k = a r_{k−1} + (1 − a)(θ_k − θ_{k−1}) / h with a = exp(−2π f h): the finite
    difference through a first-order low-pass of cut-off f [Hz]. State (θ_{k−1}, r_{k−1});
    the output r_k has direct feedthrough of θ_k, so the estimate uses the reading of its
    own sample.
    """
    a, g = filter_pole(cutoff_hz, period), (1.0 - filter_pole(cutoff_hz, period)) / period
    I, Z = np.eye(size), np.zeros((size, size))
    A = np.block([[Z, Z], [-g * I, a * I]])
    B = np.vstack([I, g * I])
    C = np.hstack([-g * I, a * I])
    return LinearSystem(A, B, C, g * I, period)


def _rotation_quaternion(theta) -> np.ndarray:
    """The unit quaternion of the rotation vector θ (3,) [rad] (float)."""
    angle = float(np.linalg.norm(theta))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * np.asarray(theta, float))])
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) / angle * np.asarray(theta, float))])


@TemplateSystem.define("ObjectPoseCamera_", T_list=SCALARS)
def ObjectPoseCamera_(T):
    class Impl(LeafSystem_[T]):
        """A camera that tracks the object: noisy poses, sampled, delivered late.

        Args:
            nx: the plant state's size; quaternion_q, position_q: (4,), (3,) the object's pose in q.
            frame_period: T_c [s] between frames.
            latency_frames: n: a frame is delivered n T_c after it is taken, then held
                for a frame (a controller updating at the very instant of delivery uses
                it from its next update).
            position_noise: σ_p [m]; rotation_noise: σ_r [rad] per axis of a rotation
                vector applied to the true attitude; seed: the scenario seed (the noise
                of frame k is the k-th sample of its :class:`NoiseStream`: position,
                then rotation, unit Gaussian).

        Input ports: ``plant_state``;
        ``estimate`` (7): the estimator's pose when a frame is taken, recorded with the
        frame so that it can be compared with the frame when the frame arrives.
        Output port ``frame`` (15): the delivered frame's pose (7: quaternion w x y z,
        p_WO [m]), the estimate recorded with it (7), and when it was taken (1) [s]; one
        port, so that the framework calls the camera once per frame for all three.

        Discrete state: the last n + 1 frames (7 each, oldest first), the n + 1
        recorded estimates, the n + 1 frame times. :meth:`set_initial_state` fills the
        buffers with the initial pose, taken at t = −(n + 1) T_c … −T_c.
        """

        def _construct(self, nx, quaternion_q, position_q, frame_period, latency_frames, position_noise=0.0,
                       rotation_noise=0.0, seed=0, converter=None):  # fmt: skip
            LeafSystem_[T].__init__(self, converter)
            self._args = (nx, quaternion_q, position_q, frame_period, latency_frames, position_noise, rotation_noise, seed)
            self._pose_q = np.r_[np.asarray(quaternion_q), np.asarray(position_q)]
            self._period = frame_period
            self._frames = n = latency_frames + 1
            self._sigma = (position_noise, rotation_noise)
            self._state_port = self.DeclareVectorInputPort("plant_state", nx)
            noisy = position_noise > 0 or rotation_noise > 0
            self._noise = NoiseStream(6, seed, NOISE_STREAMS["camera_noise"]) if noisy else None
            self._estimate_port = self.DeclareVectorInputPort("estimate", 7)
            self._memory = self.DeclareDiscreteState(15 * n)  # frames, estimates, times
            self._slices = (slice(0, 7 * n), slice(7 * n, 14 * n), slice(14 * n, 15 * n))
            #: Indices of the state that are clock readings (the frame times): they advance
            #: with time, so an operating point's residual leaves them out.
            self.clock_states = np.arange(14 * n, 15 * n)
            self.DeclarePeriodicDiscreteUpdateEvent(frame_period, 0.0, self._update)
            self.DeclareVectorOutputPort("frame", 15, self._calc_frame, {self.xd_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _calc_frame(self, context, output: BasicVector_[T]):
            memory = context.get_discrete_state(self._memory).CopyToVector()
            n = self._frames
            output.SetFromVector(np.concatenate([memory[:7], memory[7 * n : 7 * n + 7], memory[14 * n : 14 * n + 1]]))

        def _frame(self, context):
            """(7,) the frame the camera takes now: the true pose with noise."""
            pose = self._state_port.Eval(context)[self._pose_q]
            if self._noise is None or T is not float:
                return pose
            n = self._noise.at(context.get_time(), self._period)
            quaternion = quaternion_product(_rotation_quaternion(self._sigma[1] * n[3:]), pose[:4])
            return np.r_[quaternion / np.linalg.norm(quaternion), pose[4:] + self._sigma[0] * n[:3]]

        def _update(self, context, discrete_state):
            memory = context.get_discrete_state(self._memory).CopyToVector()
            frames, estimates, times = (memory[part] for part in self._slices)
            new = [
                np.concatenate([frames[7:], as_scalar(self._frame(context), T)]),
                np.concatenate([estimates[7:], self._estimate_port.Eval(context)]),
                np.concatenate([times[1:], as_scalar([context.get_time()], T)]),
            ]
            discrete_state.set_value(self._memory, np.concatenate(new))

        def set_initial_state(self, context, x) -> None:
            """Frames of the object at rest at its pose in plant state x (a context of this system)."""
            pose = np.asarray(x, float)[self._pose_q]
            n = self._frames
            times = -self._period * np.arange(n, 0, -1)
            context.SetDiscreteState(self._memory, np.concatenate([np.tile(pose, n), np.tile(pose, n), times]))

    return Impl


ObjectPoseCamera = ObjectPoseCamera_[None]


#: Stream of the scenario seed that encoder offsets are drawn from (link lengths: 1).
JOINT_OFFSET_STREAM = 2


#: Stream of the scenario seed that the encoders' periodic errors are drawn from (see draw_encoder_harmonics).
ENCODER_HARMONIC_STREAM = 8


def periodic_error(harmonics: np.ndarray, theta, slope: bool = False):
    """Each encoder's periodic error e(θ) = a₁ sin(θ + φ₁) + a₂ sin(2θ + φ₂) [rad] at joint angles θ (any scalar type),
    or with ``slope`` its derivative e'(θ) [rad/rad]; ``harmonics`` (n, 4) as :func:`draw_encoder_harmonics` draws them."""
    a1, p1, a2, p2 = np.asarray(harmonics, float).T
    if slope:
        return a1 * np.cos(theta + p1) + 2.0 * a2 * np.cos(2.0 * theta + p2)
    return a1 * np.sin(theta + p1) + a2 * np.sin(2.0 * theta + p2)


def draw_encoder_harmonics(uncertainty, seed: int, joints: int) -> np.ndarray | None:
    """(n, 4) each encoder's periodic error a₁, φ₁, a₂, φ₂ [rad] of a run, or None without one.

    The amplitudes are N(0, σ²) with σ = ``encoder_harmonic_error``, the phases uniform
    in [0, 2π), from the scenario seed's stream :data:`ENCODER_HARMONIC_STREAM`.
    """
    sigma = uncertainty.encoder_harmonic_error
    if sigma == 0:
        return None
    rng = np.random.default_rng([seed, ENCODER_HARMONIC_STREAM])
    amplitude, phase = rng.normal(0.0, sigma, (joints, 2)), rng.uniform(0.0, 2 * np.pi, (joints, 2))
    return np.column_stack([amplitude[:, 0], phase[:, 0], amplitude[:, 1], phase[:, 1]])


def draw_joint_offsets(uncertainty, seed: int, joints: int) -> np.ndarray:
    """(n,) the encoders' zero offsets of a run of a hand of n joints, N(0, σ²) with σ = ``joint_offset_error`` [rad]."""
    sigma = uncertainty.joint_offset_error
    if sigma == 0:
        return np.zeros(joints)
    return np.random.default_rng([seed, JOINT_OFFSET_STREAM]).normal(0.0, sigma, joints)


@TemplateSystem.define("SampledNoise_", T_list=SCALARS)
def SampledNoise_(T):
    class Impl(LeafSystem_[T]):
        """Unit Gaussian white noise on a port, a new sample every ``period``: sample k holds over [k h, (k + 1) h).

        The samples are a :class:`NoiseStream`'s, so the output depends on time only: no
        state and no update event (Drake's ``RandomSource`` steps its generator in an
        unrestricted update, which costs every system's cached values at each sample).

        Args:
            size: number of channels; period: h [s]; seed, stream: the stream's seed.

        Output port ``y`` (size).
        """

        def _construct(self, size: int, period: float, seed: int, stream: int, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._args = (size, period, seed, stream)
            self._noise = NoiseStream(size, seed, stream)
            self.DeclareVectorOutputPort("y", size, self._calc, {self.time_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _calc(self, context, output: BasicVector_[T]):
            output.SetFromVector(as_scalar(self._noise.at(values_of(context.get_time()), self._args[1]), T))

    return Impl


SampledNoise = SampledNoise_[None]


def select_rows(builder, name: str, port, rows) -> object:
    """A C++ gain picking ``rows`` of a vector output port; returns the gain's output port."""
    selector = np.zeros((len(rows), port.size()))
    selector[np.arange(len(rows)), rows] = 1.0
    gain = builder.AddNamedSystem(name, MatrixGain(selector))
    builder.Connect(port, gain.get_input_port())
    return gain.get_output_port()


def add_sensing(
    builder: DiagramBuilder, config: ScenarioConfig, plant: MultibodyPlant, hand: HandModel, grasp: Grasp,
    offsets: np.ndarray, initial_states: dict, noise: bool = True,
) -> tuple[OutputPort, FingertipPoseEstimator | ObjectStateFilter | None]:  # fmt: skip
    """Add the scenario's sensors between ``plant`` and the controller; return the port of what it sees, and the estimator.

    Args:
        builder: the loop's DiagramBuilder.
        config: the scenario (its ``sensing`` section, the control period).
        plant: the simulated plant.
        hand: the controller's HandModel (the plant's state layout).
        grasp: the planned grasp.
        offsets: (n,) encoder zero offsets [rad] (:func:`draw_joint_offsets`).
        initial_states: filled with {system name: discrete state at the start} for the
            C++ systems added here that need one (the rate filter at rest).
        noise: add the noise sources (False for linearisation).

    Returns:
        An output port in the plant's state layout (nq + nv), the plant's own state
            port when every sensor is ideal, else a Multiplexer of the sensors' outputs.
        The object's estimator, a FingertipPoseEstimator or an ObjectStateFilter whose
            ``contact_torques`` and ``object_acceleration`` inputs the caller connects, or None.
    """
    sensing = config.sensing
    state = plant.get_state_output_port()
    zero = encoder_zero(config, hand.n)
    uncertainty = config.uncertainty
    encoders = sensing.encoders or np.any(offsets != 0) or np.any(zero != 0) or uncertainty.encoder_errors
    if not encoders and sensing.object_pose_source == "true":
        return state, None
    nq, nv = hand.nq, hand.nv
    period = config.control_period
    pose_q = np.r_[hand.object_quaternion_q, hand.object_position_q]
    x0 = np.r_[grasp.q, np.zeros(nv)]
    twist_v = nq + np.r_[hand.object_angular_v, hand.object_linear_v]
    if encoders:
        sigma = sensing.joint_angle_noise if noise else 0.0
        step = sensing.joint_angle_resolution
        harmonics = draw_encoder_harmonics(uncertainty, config.seed, hand.n)
        reader = builder.AddNamedSystem("encoders", Encoders(nq + nv, hand.hand_q, offsets, sigma, step, period, config.sensor_seed, zero,
                                                             harmonics, uncertainty.joint_compliance))  # fmt: skip
        builder.Connect(state, reader.GetInputPort("plant_state"))
        angles = reader.get_output_port()
        if sensing.velocity_filter_hz > 0:
            rates_system = builder.AddNamedSystem("joint_rate_filter", rate_filter(sensing.velocity_filter_hz, period, hand.n))
            builder.Connect(angles, rates_system.get_input_port())
            rates = rates_system.get_output_port()
            # At rest on the first (noise-free) reading.
            initial_states["joint_rate_filter"] = np.r_[np.asarray(x0[hand.hand_q]) + offsets - zero, np.zeros(hand.n)]
        else:
            rates = select_rows(builder, "true_joint_rates", state, nq + hand.hand_v)
    else:
        angles = select_rows(builder, "true_joint_angles", state, hand.hand_q)
        rates = select_rows(builder, "true_joint_rates", state, nq + hand.hand_v)
    estimator = None
    if sensing.object_pose_source in ("camera", "fingertips"):
        camera_on = sensing.object_pose_source == "camera"
        frame = 1.0 / sensing.camera_rate_hz
        estimator = builder.AddNamedSystem("fingertip_pose", FingertipPoseEstimator(
            hand, x0, period, frame, sensing.camera_fusion_hz if camera_on else 0.0))  # fmt: skip
        builder.Connect(angles, estimator.GetInputPort("joint_angles"))
        builder.Connect(rates, estimator.GetInputPort("joint_rates"))
        motion = builder.AddNamedSystem("estimated_object", Demultiplexer([7, 6]))
        builder.Connect(estimator.GetOutputPort("object_motion"), motion.get_input_port())
        pose, twist = motion.get_output_port(0), motion.get_output_port(1)
    elif sensing.object_pose_source == "filter":
        frame = 1.0 / sensing.camera_rate_hz
        estimator = builder.AddNamedSystem("object_filter", ObjectStateFilter(
            hand, filter_settings(config, hand, grasp), x0, period, frame, steady=not noise))  # fmt: skip
        builder.Connect(angles, estimator.GetInputPort("joint_angles"))
        builder.Connect(rates, estimator.GetInputPort("joint_rates"))
        if sensing.filter_kinematics == "network":
            add_joint_odometry(builder, config, hand, angles, estimator)
        estimate = estimator.GetOutputPort("estimate")
        parts = builder.AddNamedSystem("estimated_object", Demultiplexer([7, 6, 6, 4, estimate.size() - 23]))
        builder.Connect(estimate, parts.get_input_port())
        pose, twist = parts.get_output_port(0), parts.get_output_port(1)
    if sensing.object_pose_source in CAMERA_SOURCES:
        latency = round(sensing.camera_latency_s / frame)
        p_sigma, r_sigma = (sensing.camera_position_noise, sensing.camera_orientation_noise) if noise else (0.0, 0.0)
        camera = builder.AddNamedSystem("camera", ObjectPoseCamera(
            nq + nv, hand.object_quaternion_q, hand.object_position_q, frame, latency, p_sigma, r_sigma, config.sensor_seed))  # fmt: skip
        builder.Connect(state, camera.GetInputPort("plant_state"))
        builder.Connect(pose, camera.GetInputPort("estimate"))
        builder.Connect(camera.GetOutputPort("frame"), estimator.GetInputPort("camera_frame"))
    elif sensing.object_pose_source == "true":
        pose = select_rows(builder, "true_object_pose", state, pose_q)
        twist = select_rows(builder, "true_object_twist", state, twist_v)
    view = builder.AddNamedSystem("measured_state", Multiplexer([hand.n, 7, hand.n, 6]))
    for i, port in enumerate((angles, pose, rates, twist)):
        builder.Connect(port, view.get_input_port(i))
    return view.get_output_port(), estimator


def add_force_noise(builder, config, hand, grasp, contact_torque, noise: bool = True):
    """Add the fingertip force sensors' noise to the measured contact torques; return the port the controller reads.

    The controller reads forces as φ_m = −κ⁻ᵀτ_c, so noise ν (3F, σ = ``force_noise`` N
    per component, one sample per control period) on the forces is added to τ_c as
    −κ₀ᵀν with κ₀ the finger Jacobians of the planned grasp: exactly σ at the grasp,
    within the Jacobians' change over the motion elsewhere.
    """
    sigma = config.sensing.force_noise
    if sigma == 0 or not noise:
        return contact_torque
    x0 = np.r_[grasp.q, np.zeros(hand.nv)]
    kappa = hand.kinematics(x0).kappa
    n = hand.n
    gain = np.zeros((hand.F * hand.J, 3 * hand.F))  # in the joint slots, then the hand's joints' rows
    for i in range(hand.F):
        gain[hand.J * i : hand.J * i + hand.J, 3 * i : 3 * i + 3] = -sigma * kappa[i].T
    gain = hand.unpadded(gain)
    scaled = builder.AddNamedSystem("force_noise_gain", MatrixGain(gain))
    noise = builder.AddNamedSystem("force_noise", SampledNoise(3 * hand.F, config.control_period, config.sensor_seed,
                                                               NOISE_STREAMS["force_noise"]))  # fmt: skip
    builder.Connect(noise.get_output_port(), scaled.get_input_port())
    adder = builder.AddNamedSystem("force_noise_adder", Adder(2, n))
    builder.Connect(contact_torque, adder.get_input_port(0))
    builder.Connect(scaled.get_output_port(), adder.get_input_port(1))
    return adder.get_output_port()


@TemplateSystem.define("FingertipPoseEstimator_", T_list=SCALARS)
def FingertipPoseEstimator_(T):
    class Impl(LeafSystem_[T]):
        """The object's pose and twist from the measured joint motion, by the grasp's own kinematics.

        A hand estimates the object from how its fingertips move: with no slip the
        contact points move with the object, κ_h Θ̇ = Gᵀ u̇, so the twist is the least-
        squares u̇ = (G Gᵀ)⁻¹ G κ_h Θ̇ (the contacts, G and κ_h of the nominal model at
        the measured Θ and the estimated pose), and the pose is its integral over the
        control period: p ← p + h v, q ← exp(h ω) ⊗ q. Rolling is no error to this (the
        fingertip spheres' centres alone would be); slip, noise and model errors make
        the integral drift.

        With a camera (``fusion_hz`` > 0) a complementary filter removes the drift: at
        the first update after a frame arrives, the frame is compared with the estimate
        the camera recorded when it took it, and a share 1 − exp(−2π f T_c) of the
        difference (position, rotation vector) is added to the estimate. The kinematics
        carry the fast motion, free of the camera's latency and noise; the camera the
        slow truth.

        Args:
            hand: the controller's float HandModel; x0: the plant state the estimate
                starts from (the planned grasp at rest: the pose is known at the start).
            period: the control period h [s].
            frame_period: T_c [s]; fusion_hz: the camera correction's cut-off [Hz] (0: no camera).

        Input ports: ``joint_angles`` (n) [rad] and ``joint_rates`` (n) [rad/s], measured;
        with a camera ``camera_frame`` (15), :class:`ObjectPoseCamera`'s ``frame``.
        Output port ``object_motion`` (13): the pose (7: quaternion, p_WO [m]), then the
        twist (6: ω_WO [rad/s], v_WO [m/s]); the update reads it too, so the framework
        calls this system twice per control period. Discrete state: the pose estimate
        (7), then the time of the last frame it was corrected with [s].
        """

        def _construct(self, hand, x0, period, frame_period=0.0, fusion_hz=0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._args = (hand, x0, period, frame_period, fusion_hz)
            self._hand = hand.converted(T)
            self._x = as_scalar(np.asarray(x0, float), T)
            self._pose_q = np.r_[hand.object_quaternion_q, hand.object_position_q]
            self._period = period
            self._gain = 1.0 - filter_pole(fusion_hz, frame_period) if fusion_hz > 0 else 0.0
            if T is float:  # the compiled output's and update's arguments
                self._geometric = hand.parameters.geometric
                q0 = np.asarray(x0, float)
                self._q_rest = np.r_[hand.padded(q0[: hand.n]), q0[hand.n : hand.nq]]  # in the joint slots
                self._padded = hand.padded
                self._no_frame = np.zeros(15)
            self._angles_port = self.DeclareVectorInputPort("joint_angles", hand.n)
            self._rates_port = self.DeclareVectorInputPort("joint_rates", hand.n)
            if fusion_hz > 0:
                self._camera = self.DeclareVectorInputPort("camera_frame", 15)
            self._memory = self.DeclareDiscreteState(8)
            self.clock_states = np.array([7])  # the time of the last frame used (see ObjectPoseCamera)
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            self._motion = self.DeclareVectorOutputPort(
                "object_motion", 13, self._calc_motion, {self.xd_ticket(), self._angles_port.ticket(), self._rates_port.ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def twist(self, context):
            """(ω_WO, v_WO) (6,) from the measured joint rates at the estimated pose."""
            hand = self._hand
            x = self._x.copy()
            x[hand.hand_q] = self._angles_port.Eval(context)
            x[self._pose_q] = context.get_discrete_state(self._memory).CopyToVector()[:7]
            u_dot = hand.rolling_twist(x, self._rates_port.Eval(context))  # (v_WO, ω_WO)
            return np.concatenate([u_dot[3:], u_dot[:3]])

        def _calc_motion(self, context, output: BasicVector_[T]):
            pose = context.get_discrete_state(self._memory).CopyToVector()[:7]
            if T is float:
                angles, rates = self._angles_port.Eval(context), self._rates_port.Eval(context)
                output.SetFromVector(estimator_motion(self._q_rest, self._padded(angles), self._padded(rates), pose, *self._geometric))
                return
            output.SetFromVector(np.concatenate([pose, self.twist(context)]))

        def _update(self, context, discrete_state):
            if T is float:
                memory = context.get_discrete_state(self._memory).get_value()
                frame = self._camera.Eval(context) if self._gain > 0 else self._no_frame
                twist = self._motion.Eval(context)[7:]
                discrete_state.set_value(self._memory, estimator_update(memory, twist, self._period, self._gain, frame))
                return
            memory = context.get_discrete_state(self._memory).CopyToVector()
            omega_v = self._motion.Eval(context)[7:]
            h = self._period
            quaternion = quaternion_product(small_rotation_quaternion(h * omega_v[:3]), memory[:4])
            position = memory[4:7] + h * omega_v[3:]
            last = memory[7:8]
            if self._gain > 0:
                frame = self._camera.Eval(context)
                camera, then, frame_time = frame[:7], frame[7:14], frame[14:]
                if values_of(frame_time[0]) > values_of(last[0]):
                    position = position + self._gain * (camera[4:] - then[4:])
                    correction = self._gain * quaternion_error(camera[:4], then[:4])
                    quaternion = quaternion_product(small_rotation_quaternion(correction), quaternion)
                    last = frame_time
            quaternion = quaternion / np.sqrt(quaternion @ quaternion)
            discrete_state.set_value(self._memory, np.concatenate([quaternion, position, last]))

        def set_initial_state(self, context, x) -> None:
            """The pose of plant state x, and no frame used yet."""
            pose = np.asarray(x, float)[self._pose_q]
            context.SetDiscreteState(self._memory, np.r_[pose, -1e9])

    return Impl


FingertipPoseEstimator = FingertipPoseEstimator_[None]
