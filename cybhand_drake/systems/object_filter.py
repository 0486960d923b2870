"""The object-state filter as a LeafSystem: the object's pose and twist, and its load, believed from what the hand measures.

:class:`ObjectStateFilter` steps the error-state Kalman filter and the load
identification of :mod:`cybhand_drake.estimation` at the control period. Its
covariances come from the scenario: the encoders' noise and step, the camera's noise,
the force sensors' noise (``sensing``), and the relative kinematic error
(``uncertainty.link_length_error`` + ``joint_offset_error``) that sizes the offset
between the kinematic and the true pose. :func:`filter_settings` derives them;
:func:`add_object_filter` wires the filter where :func:`~cybhand_drake.systems.sensing.add_sensing`
puts an object-pose source.

Built for linearisation (``steady=True``) the filter runs with the constant gains it
reaches after :data:`STEADY_SECONDS` at rest (:func:`steady_state_gains`), in float and
AutoDiffXd alike, and its state is the nominal estimate alone (no covariance): the
linear model then holds the filter's dynamics at those gains, and the load stays at
its value (a converged identification's gain is zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.estimation import (
    ERROR_SIZE,
    MEMORY,
    filter_step,
    fingertip_measurements,
    initial_memory,
    load_step,
    rolling_twist_map,
)
from cybhand_drake.errors import ConfigError
from cybhand_drake.grasp_planner import rest_squeeze
from cybhand_drake.grasp_math import finger_force_solve, quaternion_error, quaternion_product, small_rotation_quaternion
from cybhand_drake.kernels import finger_kinematics
from cybhand_drake.scalar import SCALARS, as_scalar, values_of
from cybhand_drake.systems.lowpass import filter_pole
from cybhand_drake.systems.neural import load_mapper_network
from cybhand_drake.systems.odometry import JOINT_POSE_SIZE

__all__ = [
    "FilterSettings",
    "ObjectStateFilter",
    "ObjectStateFilter_",
    "STEADY_SECONDS",
    "filter_settings",
    "steady_memory",
    "steady_state_gains",
]

#: Where a steady-gain filter's state keeps the pressing forces (after the memory up to its time).
_STEADY_NORMAL = slice(MEMORY["time"].stop, None)
#: How long the steady gains' covariance is stepped at rest [s].
STEADY_SECONDS = 1.0
#: The joint readings serve twice, as contact distances and, differenced, as the rolling
#: twist, and the filter does not model the correlation: the contact distances count at
#: half weight (their variance times this). Measured on ``realistic`` (seed 0, 5 s):
#: at full weight, consistency 0.93 and 0.102 mm RMS; at half, 0.95 and 0.099 mm (a
#: quarter, 0.95 and 0.095 mm, would count them less than their two uses say).
SHARED_READINGS = 2.0
#: The identification's window [s]: long enough that the velocity change it reads
#: (the acceleration's integral) is far above the filter's velocity noise.
LOAD_WINDOW = 0.03
#: filter_step's ``joint_pose`` when the fingertips' contact distances are fused.
_NO_JOINT_POSE = np.zeros(0)


@dataclass(frozen=True)
class FilterSettings:
    """What the filter assumes, all from the scenario (see :func:`filter_settings`).

    Attributes:
        noise: (11,) the values of :data:`cybhand_drake.estimation.NOISE`.
        dynamics: (12,) gravity (3,) [m/s²] and the model object's rotational inertia
            about O in O, row-major [kg m²].
        memory: (memory_size(F),) the memory at the start: the planned pose at rest, no
            offset, the model's mass with its centre at O, and their covariances.
        camera: whether camera frames are fused; identify: whether the load is identified.
        joint_pose: whether the joints' pose comes through a learned forward map
            (``sensing.filter_kinematics: network``: an input ``joint_pose``), in place
            of the fingertips' contact distances.
    """

    noise: np.ndarray
    dynamics: np.ndarray
    memory: np.ndarray
    camera: bool
    identify: bool
    joint_pose: bool = False


def _offset_covariance(hand, memory, angles, noise, sigma_length, sigma_offset) -> np.ndarray:
    """(6, 6) covariance of the offset b that the hand's kinematic errors give at the grasp.

    Each fingertip centre is off by the link-length errors (σ_L times each link's
    vector along its chain, from its first joint to the sphere centre) and the joint zero
    offsets (σ_θ through its Jacobian); the offset is the least-squares pose that
    explains the F contact distances those errors change. Its rotation part,
    for an object whose contacts fix no attitude (a sphere), is σ_L + σ_θ [rad].
    """
    parameters = hand.parameters
    angles = hand.padded(angles)
    H, _, _ = fingertip_measurements(memory, angles, noise, *parameters.geometric, hand.geometry.tip_radius)
    R_WB, p_WB, a_W, o_W = finger_kinematics(angles, parameters.X_PF, parameters.axis, parameters.X_MB)
    F, last = hand.F, hand.J - 1
    variances = np.empty(F)
    for i in range(F):
        p_WS = p_WB[i, last] + R_WB[i, last] @ parameters.p_TipS[i]
        first = hand.J - hand.joint_counts[i]  # the finger's first joint's slot
        links = [o_W[i, j + 1] - o_W[i, j] for j in range(first, last)] + [p_WS - o_W[i, last]]  # (zero-length ones add nothing)
        J = np.column_stack([np.cross(a_W[i, j], p_WS - o_W[i, j]) for j in range(hand.J)])
        cov = sigma_length**2 * sum(np.outer(l, l) for l in links) + sigma_offset**2 * J @ J.T
        n = -H[i, 3:6]
        variances[i] = n @ cov @ n
    Hb = H[:, 12:18]
    pinv = np.linalg.pinv(Hb)
    cov = pinv @ np.diag(variances) @ pinv.T
    unseen = np.linalg.norm(Hb[:, :3], axis=0) < 1e-9
    cov[np.ix_(unseen, unseen)] += np.diag(np.full(unseen.sum(), (sigma_length + sigma_offset) ** 2))
    return cov + 1e-18 * np.eye(6)


def _offset_walk(config, rho: float) -> float:
    """The relative error whose steps the offset walks by: ρ, or with the joints' pose the network's own map error where it was measured."""
    if config.sensing.filter_kinematics != "network":
        return rho
    measured = load_mapper_network(config.checkpoint, config.grasp).map_relative_error
    return rho if measured is None else measured


def filter_settings(config, hand, grasp) -> FilterSettings:
    """The filter's noise, its start and its prior, from the scenario's ``sensing`` and ``uncertainty``.

    - encoders: σ_θ² + s²/12 (the reading's noise and its rounding), and the joint
      rates' variance after the rate filter (:func:`~cybhand_drake.systems.sensing.rate_filter`);
      the contact distances' times :data:`SHARED_READINGS`;
    - camera: σ_r, σ_p as configured;
    - force sensors: σ_f as configured (the process noise follows from it and the load's uncertainty);
    - kinematic error ρ = σ_L + σ_θ (relative link-length error, encoder zero offsets
      in rad: a fingertip's error per unit of length it swings); the offset walks by
      steps of ρ times the distance moved, or with ``filter_kinematics: network`` of the
      network's own error where its fit on logs measured it
      (:attr:`~cybhand_drake.network.Network.map_relative_error`: its odometry is as far
      off as its map). Measured on ``miscalibrated_occluded`` over 4 noise seeds, the
      fine-tuned network at 240 s: 0.122 mm RMS with ρ, 0.09 mm with its own 1.4 %
      (the joints' pose then starting from the plant's angles; 0.103 mm from its latched
      first reading);
    - the offset's prior from the same errors at the grasp (:func:`_offset_covariance`),
      or none with ``filter_kinematics: network``: the joints' pose starts at the planned
      grasp's, as the filter does (measured on the study's ``*_occluded`` runs over 8 noise
      seeds, the networks' RMS position error with the camera lost fell 10-15 %);
      the pose and twist are known at the start (the planned grasp at rest);
    - load: the model's mass, σ = half of it; its centre at O, σ = the object's largest half extent;
    - squeeze: what each fingertip presses with at rest (:func:`~cybhand_drake.grasp_planner.rest_squeeze`).
    """
    sensing, uncertainty = config.sensing, config.uncertainty
    length = uncertainty.link_length_error
    sigma_length = float(np.std(length)) if isinstance(length, tuple) else float(length)
    sigma_offset = uncertainty.joint_offset_error
    half = np.asarray(hand.geometry.object_half_size, float)
    radius = float(np.max(half))
    camera = sensing.object_pose_source == "filter"  # the "filter" source always fuses the camera
    identify = sensing.identify_object
    encoder_variance = sensing.joint_angle_noise**2 + sensing.joint_angle_resolution**2 / 12.0
    # The rate filter's stationary variance for white readings: g² σ² 2 / (1 + a).
    a = filter_pole(sensing.velocity_filter_hz, config.control_period)
    gain = (1.0 - a) / config.control_period
    rate_variance = 2.0 * gain**2 * encoder_variance / (1.0 + a) if sensing.velocity_filter_hz > 0 else 0.0
    squeeze = rest_squeeze(hand, grasp, config.grasp)  # what each fingertip presses with at rest [N]
    noise = np.array([
        SHARED_READINGS * encoder_variance,
        sensing.camera_orientation_noise,
        sensing.camera_position_noise,
        sigma_length + sigma_offset,
        sensing.force_noise,
        LOAD_WINDOW if identify else 0.0,
        radius,
        rate_variance + 1e-12,
        squeeze,
        hand.geometry.stiffness,
        _offset_walk(config, sigma_length + sigma_offset),
    ])  # fmt: skip
    pose = np.r_[grasp.q[hand.object_quaternion_q], grasp.q[hand.object_position_q]]
    mass = hand.object_mass
    load_cov = np.diag([(0.5 * mass) ** 2, *([(mass * radius) ** 2] * 3)])
    known = 1e-12 * np.eye(ERROR_SIZE)  # the pose and twist at the start: the planned grasp at rest
    memory = initial_memory(hand.F, pose, known, np.r_[mass, 0.0, 0.0, 0.0], load_cov, squeeze)
    joint_pose = sensing.filter_kinematics == "network"
    if not joint_pose:
        known[12:, 12:] = _offset_covariance(hand, memory, grasp.q[hand.hand_q], noise, sigma_length, sigma_offset)
    memory[MEMORY["covariance"]] = known.ravel()
    dynamics = np.r_[np.asarray(hand.gravity, float), np.ravel(hand.I_O)]
    return FilterSettings(noise=noise, dynamics=dynamics, memory=memory, camera=camera, identify=identify,
                          joint_pose=joint_pose)  # fmt: skip


def steady_state_gains(hand, settings: FilterSettings, angles, period: float, frame_period: float) -> tuple:
    """The gains the filter reaches at rest: (K_fingertips (18, F), K_rolling (18, 6), K_camera (18, 6) or None).

    The filter is stepped for :data:`STEADY_SECONDS` with the object still and
    measurements that agree with it; the gains are read from the posterior covariance
    P⁺ as K = P⁺ Hᵀ R⁻¹: the fingertips' and the rolling rate's at a step without a
    frame, the camera's at the last step with one.
    """
    parameters = hand.parameters
    geometric, tip = parameters.geometric, hand.geometry.tip_radius
    memory = settings.memory.copy()
    pose = memory[MEMORY["pose"]].copy()
    frame = np.r_[pose, pose, -1e9]
    angles, still = hand.padded(angles), np.zeros(hand.F * hand.J)
    steps = int(round(STEADY_SECONDS / period))
    camera_gain = None
    for k in range(1, steps + 1):
        t = k * period
        taken = np.floor(t / frame_period) * frame_period if settings.camera else -1e9
        new = settings.camera and taken > frame[14]
        frame[14] = taken
        memory = filter_step(memory, t, angles, still, frame, _NO_JOINT_POSE, settings.noise, settings.dynamics, *geometric, tip)[: memory.size]
        P = memory[MEMORY["covariance"]].reshape(ERROR_SIZE, ERROR_SIZE)
        if new:
            camera_gain = P[:, :6] / np.r_[[settings.noise[1] ** 2] * 3, [settings.noise[2] ** 2] * 3]
        else:
            H, _, variances = fingertip_measurements(memory, angles, settings.noise, *geometric, tip)
            fingertip_gain = P @ H.T / variances
            M = rolling_twist_map(memory, angles, *geometric)
            rate_gain = P[:, 6:12] @ np.linalg.inv(settings.noise[7] * M @ M.T)
    return fingertip_gain, rate_gain, camera_gain


@TemplateSystem.define("ObjectStateFilter_", T_list=SCALARS)
def ObjectStateFilter_(T):
    class Impl(LeafSystem_[T]):
        """The object's pose, twist, kinematic offset and load, filtered from the hand's measurements.

        The model, its measurements and what it leaves out are those of
        :mod:`cybhand_drake.estimation`. The output is the posterior at the context's
        time: at a control update, the last posterior predicted to now and corrected by
        the joint angles read now and any camera frame delivered since; the update
        stores it, then advances the load identification with the measured contact
        torques (so the output never depends on the contact torques of its own step).

        Args:
            hand: the controller's float HandModel; settings: :func:`filter_settings`.
            x0: the plant state at the start (the planned grasp at rest).
            period: the control period h [s]; frame_period: the camera's T_c [s].
            steady: run with the constant gains of :func:`steady_state_gains` and keep
                no covariance (for linearisation).

        Input ports: ``joint_angles`` (n) [rad], ``joint_rates`` (n) [rad/s],
        ``contact_torques`` (n) [N m] (the measured τ_c: the pressing forces and the
        load's readings, used by the update only), ``object_acceleration`` (6: a_WO
        [m/s²], α_WO [rad/s²], in W: the controller's commanded ü_c as the actuators
        deliver it, :func:`~cybhand_drake.systems.actuation.delivered`, sampled at every
        plant step, so that it holds what acted over the plant's last step; from a system
        without direct feedthrough); with a
        camera, ``camera_frame`` (15,
        :class:`~cybhand_drake.systems.sensing.ObjectPoseCamera`'s ``frame``); with
        ``settings.joint_pose``, ``joint_pose`` (43,
        :class:`~cybhand_drake.systems.odometry.JointOdometry`'s, fused in place of the
        fingertips' contact distances).

        Output port ``estimate``: the posterior, laid out as
        :data:`cybhand_drake.estimation.MEMORY` (when steady, :func:`steady_memory`'s
        part of it), then the F fingertip measurements' normalised innovations
        squared (zero when steady, and between updates).

        Discrete state: the last posterior (the output's layout without the innovations).
        """

        def _construct(self, hand, settings, x0, period, frame_period=0.01, steady=False, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._args = (hand, settings, x0, period, frame_period, steady)
            self._settings = settings
            self._steady = steady
            self._size = (steady_memory(settings.memory) if steady else settings.memory).size
            self._fingers = hand.F
            if T is float:
                parameters = hand.parameters
                self._geometric = parameters.geometric
                self._gravity = np.asarray(parameters.gravity, float)
                self._tip = hand.geometry.tip_radius
                self._padded = hand.padded
            if steady:
                self._hand = hand.converted(T)
                self._x = as_scalar(np.asarray(x0, float), T)
                self._pose_q = np.r_[hand.object_quaternion_q, hand.object_position_q]
                self._gains = steady_state_gains(hand, settings, np.asarray(x0, float)[hand.hand_q], period, frame_period)
            self._no_frame = np.r_[np.zeros(14), -np.inf]
            self._angles = self.DeclareVectorInputPort("joint_angles", hand.n)
            self._rates = self.DeclareVectorInputPort("joint_rates", hand.n)
            self._camera = self.DeclareVectorInputPort("camera_frame", 15) if settings.camera else None
            if settings.joint_pose and steady:
                raise ConfigError("sensing.filter_kinematics network is not linearised: the steady-gain filter "
                                  "holds the model's kinematics")  # fmt: skip
            self._joint_pose = self.DeclareVectorInputPort("joint_pose", JOINT_POSE_SIZE) if settings.joint_pose else None
            self._contact = self.DeclareVectorInputPort("contact_torques", hand.n)
            self._acceleration = self.DeclareVectorInputPort("object_acceleration", 6)
            self._memory = self.DeclareDiscreteState(self._size)
            #: The time stamps in the state (see ObjectPoseCamera): the last frame's and the posterior's.
            self.clock_states = np.array([MEMORY["frame_time"].start, MEMORY["time"].start])
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            inputs = [self._angles, self._rates, self._acceleration] + [p for p in (self._camera, self._joint_pose) if p is not None]
            self._estimate = self.DeclareVectorOutputPort(
                "estimate", self._size + hand.F, self._calc, {self.xd_ticket(), self.time_ticket(), *(p.ticket() for p in inputs)}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _frame(self, context):
            return self._camera.Eval(context) if self._camera is not None else self._no_frame

        def _calc(self, context, output: BasicVector_[T]):
            memory = context.get_discrete_state(self._memory).CopyToVector()
            memory[MEMORY["acceleration"]] = self._acceleration.Eval(context)  # what acted since the last posterior
            if self._steady:
                output.SetFromVector(self._steady_posterior(context, memory))
                return
            settings = self._settings
            slots = self._padded
            joint_pose = self._joint_pose.Eval(context) if self._joint_pose is not None else _NO_JOINT_POSE
            output.SetFromVector(filter_step(memory, context.get_time(), slots(self._angles.Eval(context)), slots(self._rates.Eval(context)),
                                             self._frame(context), joint_pose, settings.noise, settings.dynamics, *self._geometric,
                                             self._tip))  # fmt: skip

        def _update(self, context, discrete_state):
            posterior = self._estimate.Eval(context)[: self._size]
            if self._steady:
                posterior = posterior.copy()
                posterior[_STEADY_NORMAL] = self._pressing_forces(context, posterior)
            else:
                settings = self._settings
                dt = context.get_time() - context.get_discrete_state(self._memory).GetAtIndex(MEMORY["time"].start)
                posterior = load_step(posterior, dt, self._padded(self._angles.Eval(context)), self._padded(self._contact.Eval(context)), settings.noise,
                                      self._gravity, *self._geometric)  # fmt: skip
            discrete_state.set_value(self._memory, posterior)

        # -- the steady-gain filter, in any scalar type ---------------------------------------
        def _steady_posterior(self, context, memory):
            out = np.concatenate([memory, as_scalar(np.zeros(self._fingers), T)])
            t = context.get_time()
            dt = t - memory[MEMORY["time"].start]
            if values_of(dt) <= 1e-9:
                return out
            m = out[: self._size]
            a, alpha = m[MEMORY["acceleration"]][:3], m[MEMORY["acceleration"]][3:]
            w, v = m[7:10].copy(), m[10:13].copy()
            m[0:4] = _normalised(quaternion_product(small_rotation_quaternion(dt * w + 0.5 * dt * dt * alpha), m[0:4]))
            m[4:7] = m[4:7] + dt * v + 0.5 * dt * dt * a
            m[7:10] = w + dt * alpha
            m[10:13] = v + dt * a
            fingertip_gain, rate_gain, camera_gain = self._gains
            frame = self._frame(context)
            if camera_gain is not None and values_of(frame[14]) > values_of(m[MEMORY["frame_time"].start]):
                innovation = np.concatenate([quaternion_error(frame[0:4], frame[7:11]), frame[4:7] - frame[11:14]])
                _apply(m, camera_gain @ innovation)
                m[MEMORY["frame_time"].start] = frame[14]
            hand = self._hand
            x = self._x.copy()
            x[hand.hand_q] = self._angles.Eval(context)
            b = m[13:19]
            x[self._pose_q] = np.concatenate([_normalised(quaternion_product(small_rotation_quaternion(b[:3]), m[0:4])), m[4:7] + b[3:]])
            contacts = hand.kinematics(x).contacts
            pressing = m[_STEADY_NORMAL]
            gaps = ((contacts.p_WS - contacts.p_WC) * contacts.n_W).sum(axis=1) - hand.geometry.tip_radius + pressing / hand.geometry.stiffness
            _apply(m, fingertip_gain @ (-gaps))
            x[self._pose_q] = m[0:7]
            u_dot = hand.rolling_twist(x, self._rates.Eval(context))  # (v_WO, ω_WO)
            _apply(m, rate_gain @ (np.concatenate([u_dot[3:], u_dot[:3]]) - m[7:13]))
            m[MEMORY["time"].start] = t
            return out

        def _pressing_forces(self, context, m):
            """(F,) the fingertips' pressing forces [N] of the measured contact torques, at the measured angles and the estimated pose."""
            hand = self._hand
            x = self._x.copy()
            x[hand.hand_q] = self._angles.Eval(context)
            x[self._pose_q] = m[0:7]
            kinematics = hand.kinematics(x)
            tau = self._contact.Eval(context)
            kappa = kinematics.kappa
            phi = -finger_force_solve(kappa, np.reshape(hand.padded(tau), (hand.F, hand.J)))
            return -(phi * kinematics.contacts.n_W).sum(axis=1)

        def set_initial_state(self, context, x) -> None:
            """The settings' start (the pose of plant state x, at rest), the time now."""
            memory = self._settings.memory.copy()
            memory[MEMORY["pose"]] = np.r_[np.asarray(x, float)[self._args[0].object_quaternion_q],
                                           np.asarray(x, float)[self._args[0].object_position_q]]  # fmt: skip
            memory[MEMORY["time"].start] = context.get_time()
            context.SetDiscreteState(self._memory, steady_memory(memory) if self._steady else memory)

    return Impl


def steady_memory(memory: np.ndarray) -> np.ndarray:
    """A steady-gain filter's state of a memory: the memory up to its time, then the pressing forces (no window, no covariance)."""
    return np.r_[memory[: MEMORY["time"].stop], memory[MEMORY["normal_forces"]]]


def _normalised(q):
    return q / np.sqrt(q @ q)


def _apply(m, dx) -> None:
    """Add an error-state correction dx (18,) to the nominal state m, in place (any scalar type)."""
    m[0:4] = _normalised(quaternion_product(small_rotation_quaternion(dx[0:3]), m[0:4]))
    m[4:19] = m[4:19] + dx[3:18]


ObjectStateFilter = ObjectStateFilter_[None]
