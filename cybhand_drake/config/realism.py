"""The sections of a scenario that make the hand real: its plant errors, its sensing, its actuation, its faults."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from cybhand_drake.config.checks import _choice, _count, _finite
from cybhand_drake.errors import ConfigError, shown

#: Where the controller's object pose comes from (:attr:`SensingConfig.object_pose_source`).
POSE_SOURCES = ("true", "camera", "fingertips", "filter")
#: Pose sources that take camera frames.
CAMERA_SOURCES = ("camera", "filter")
#: What tells the object-state filter where the joints put the object (:attr:`SensingConfig.filter_kinematics`).
FILTER_KINEMATICS = ("model", "network")
#: Fault kind → the settings it needs besides ``start`` (``duration`` is optional for every kind).
FAULT_SETTINGS = {
    "camera_dropout": (),
    "encoder_dropout": (),
    "force_sensor_stuck": ("finger",),
    "force_sensor_zero": ("finger",),
    "finger_limp": ("finger",),
    "push": ("force",),
    "mass_change": ("scale",),
}
#: The fault kinds a scenario's ``faults`` entries take (:class:`FaultConfig`).
FAULT_KINDS = tuple(FAULT_SETTINGS)
_SETTING_TEXT = {"finger": "finger (1 to the hand's fingers)", "force": "force [fx, fy, fz] in N", "scale": "scale (mass after / before)"}



@dataclass(frozen=True)
class UncertaintyConfig:
    """How the simulated plant differs from the controller's model (all off by default).

    The controller and the mapper keep the nominal model from the SDF; these numbers
    are applied to the SDF when the simulated plant is made
    (:func:`cybhand_drake.models.perturbed_models`), so the SDF stays the one source of
    geometry. Random errors are drawn from the scenario's seed.

    Attributes:
        object_mass_scale: simulated object mass / nominal [-].
        object_inertia_scale: simulated rotational inertia about the centre of mass /
            nominal, independent of the mass scale [-].
        object_com_offset: centre of mass of the simulated object in its frame O [m].
        friction_scale: fingertip–object friction coefficient / nominal [-].
        joint_damping_scale: simulated joint viscous damping / nominal [-].
        joint_coulomb_friction: dry friction torque of every joint in the plant only [N m]
            (regularised: linear below :data:`COULOMB_SLIP_SPEED`, see
            :mod:`cybhand_drake.systems.actuation`).
        link_length_error: σ of the relative length error of each finger's links [-], drawn
            per run; or explicit relative errors, finger by finger, palm to tip
            (:func:`cybhand_drake.models.link_lengths`: for the default hand eight, finger 1
            proximal, distal, finger 2 proximal, ...).
        joint_offset_error: σ of the encoders' zero offsets, one drawn per joint per run
            [rad] (the encoders read θ + offset).
        encoder_harmonic_error: σ of the amplitudes of each encoder's periodic error, its
            first and second harmonics of the joint angle, a₁ sin(θ + φ₁) + a₂ sin(2θ + φ₂),
            amplitudes and phases drawn per joint per run [rad]
            (:func:`~cybhand_drake.systems.sensing.draw_encoder_harmonics`): the eccentricity
            and the integral non-linearity of a magnetic or potentiometer encoder, which no
            offset expresses.
        joint_compliance: each joint's stiffness between motor and link [N m/rad]; 0: rigid.
            The encoders read the motor side, and the link lags it by τ/k under the torque
            τ the motor applies. Quasi-static (no spring dynamics): what a kinematic
            calibration cannot express, since the lag follows the load.
    """

    object_mass_scale: float = 1.0
    object_inertia_scale: float = 1.0
    object_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction_scale: float = 1.0
    joint_damping_scale: float = 1.0
    joint_coulomb_friction: float = 0.0
    link_length_error: float | tuple[float, ...] = 0.0
    joint_offset_error: float = 0.0
    encoder_harmonic_error: float = 0.0
    joint_compliance: float = 0.0

    def __post_init__(self):
        for name in ("object_mass_scale", "object_inertia_scale", "friction_scale"):
            _finite(f"uncertainty.{name}", getattr(self, name), positive=True)
        _finite("uncertainty.joint_damping_scale", self.joint_damping_scale, nonnegative=True)
        _finite("uncertainty.joint_coulomb_friction", self.joint_coulomb_friction, nonnegative=True)
        _finite("uncertainty.joint_offset_error", self.joint_offset_error, nonnegative=True)
        _finite("uncertainty.encoder_harmonic_error", self.encoder_harmonic_error, nonnegative=True)
        if self.encoder_harmonic_error > 0.1:
            raise ConfigError(f"uncertainty.encoder_harmonic_error σ must be at most 0.1 rad, got {self.encoder_harmonic_error}")
        _finite("uncertainty.joint_compliance", self.joint_compliance, nonnegative=True)
        object.__setattr__(self, "object_com_offset", _finite("uncertainty.object_com_offset", self.object_com_offset, size=3))
        if isinstance(self.link_length_error, (list, tuple)):
            errors = _finite("uncertainty.link_length_error", self.link_length_error, size=len(self.link_length_error))
            if min(errors) <= -0.5 or max(errors) >= 0.5:
                raise ConfigError("uncertainty.link_length_error values must lie in (-0.5, 0.5)")
            object.__setattr__(self, "link_length_error", errors)
        else:
            sigma = _finite("uncertainty.link_length_error", self.link_length_error, nonnegative=True)
            if sigma > 0.1:
                raise ConfigError(f"uncertainty.link_length_error σ must be at most 0.1, got {sigma}")
            object.__setattr__(self, "link_length_error", sigma)
        if max(abs(c) for c in self.object_com_offset) > 0.01:
            raise ConfigError("uncertainty.object_com_offset must be within 10 mm of the object's centre")

    @property
    def plant_differs(self) -> bool:
        """Whether the simulated plant's model differs from the nominal SDF."""
        return self != UncertaintyConfig(joint_offset_error=self.joint_offset_error, encoder_harmonic_error=self.encoder_harmonic_error,
                                         joint_compliance=self.joint_compliance)  # fmt: skip

    @property
    def encoder_errors(self) -> bool:
        """Whether the encoders read more than the joint angle: a zero offset, a periodic error or a compliant joint's lag."""
        return bool(self.joint_offset_error or self.encoder_harmonic_error or self.joint_compliance)


@dataclass(frozen=True)
class SensingConfig:
    """What the controller sees (by default: the true state, no delay).

    Attributes:
        joint_angle_noise: σ of white noise on each encoder reading [rad].
        joint_angle_resolution: encoder step (readings are rounded to it) [rad]; 0: none.
        velocity_filter_hz: cut-off of the first-order filter on the finite differences
            of the readings that estimate joint (and camera object) rates [Hz]; 0: the
            true rates.
        object_pose_source: "true"; "camera" (sampled at ``camera_rate_hz``, delayed by
            ``camera_latency_s``, with noise); "fingertips" (from the measured joint
            angles and the nominal kinematics, see :mod:`cybhand_drake.systems.sensing`);
            "filter" (a Kalman filter of the object's state fusing the fingertips' contact
            distances at every control step with the camera's frames at the time they
            were taken, :mod:`cybhand_drake.estimation`).
        camera_rate_hz: camera frame rate [Hz].
        camera_latency_s: age of a camera pose when the controller gets it [s].
        camera_position_noise: σ of the position noise of each camera pose [m].
        camera_orientation_noise: σ of each axis of the rotation-vector noise [rad].
        force_noise: σ of the noise on each component of the measured fingertip forces [N].
        camera_fusion_hz: with the camera, the cut-off of the correction it makes to the
            fingertip-kinematics estimate [Hz] (see
            :class:`~cybhand_drake.systems.sensing.FingertipPoseEstimator`).
        identify_object: identify the object's mass and centre of mass in the grasp from
            the measured fingertip forces, and use them in Eq. 11 (needs the "filter" source).
        filter_kinematics: with the "filter" source, where the joint readings put the
            object: "model", the fingertips' contact distances through the controller
            model's kinematics; "network", the pose that the network's forward map
            N(Θ)⁺ integrates from the readings' increments (the scenario's
            ``checkpoint``, or the hand's shipped network: a learned model corrects the
            estimate with the camera lost; :class:`~cybhand_drake.systems.odometry.JointOdometry`).
    """

    joint_angle_noise: float = 0.0
    joint_angle_resolution: float = 0.0
    velocity_filter_hz: float = 0.0
    object_pose_source: str = "true"
    camera_rate_hz: float = 100.0
    camera_latency_s: float = 0.0
    camera_position_noise: float = 0.0
    camera_orientation_noise: float = 0.0
    force_noise: float = 0.0
    camera_fusion_hz: float = 2.0
    identify_object: bool = False
    filter_kinematics: str = "model"

    def __post_init__(self):
        _finite("sensing.camera_fusion_hz", self.camera_fusion_hz, positive=True)
        _choice("sensing.filter_kinematics", self.filter_kinematics, FILTER_KINEMATICS)
        if self.filter_kinematics != "model" and self.object_pose_source != "filter":
            raise ConfigError(
                f"sensing.filter_kinematics {self.filter_kinematics!r} needs sensing.object_pose_source: filter "
                f"(the pose source is {self.object_pose_source!r})"
            )
        if not isinstance(self.identify_object, (bool, np.bool_)):
            raise ConfigError(f"sensing.identify_object must be true or false, got {shown(self.identify_object)}")
        if self.identify_object and self.object_pose_source != "filter":
            raise ConfigError(
                f"sensing.identify_object needs sensing.object_pose_source: filter (the pose source is {self.object_pose_source!r})"
            )
        for name in ("joint_angle_noise", "joint_angle_resolution", "velocity_filter_hz", "camera_latency_s",
                     "camera_position_noise", "camera_orientation_noise", "force_noise"):  # fmt: skip
            _finite(f"sensing.{name}", getattr(self, name), nonnegative=True)
        _finite("sensing.camera_rate_hz", self.camera_rate_hz, positive=True)
        _choice("sensing.object_pose_source", self.object_pose_source, POSE_SOURCES)
        if self.camera_latency_s > 0.5:
            raise ConfigError(f"sensing.camera_latency_s {self.camera_latency_s} s is longer than 0.5 s")

    @property
    def encoders(self) -> bool:
        """Whether the joint angles or rates pass through an encoder model."""
        return bool(self.joint_angle_noise or self.joint_angle_resolution or self.velocity_filter_hz)


@dataclass(frozen=True)
class ActuationConfig:
    """Between the controller's torque and the joints (by default: none of it).

    Attributes:
        torque_limit: largest torque a motor gives [N m]; None: none beyond the SDF's
            effort limits. The plant also clamps at the SDF's ``<effort>``.
        bandwidth_hz: first-order lag of each motor (torque follows the command with
            time constant 1 / (2π f)) [Hz]; 0: none.
        control_period: period of the controller, the mapper and the sensors [s]; the
            torque is held between their updates; None: the plant's time step. It must
            be a whole multiple of the plant step.
        delay_steps: commands reach the motors this many control periods late.
    """

    torque_limit: float | None = None
    bandwidth_hz: float = 0.0
    control_period: float | None = None
    delay_steps: int = 0

    def __post_init__(self):
        if self.torque_limit is not None:
            _finite("actuation.torque_limit", self.torque_limit, positive=True)
        _finite("actuation.bandwidth_hz", self.bandwidth_hz, nonnegative=True)
        if self.control_period is not None:
            _finite("actuation.control_period", self.control_period, positive=True)
        _count("actuation.delay_steps", self.delay_steps, 0, 100)


@dataclass(frozen=True)
class FaultConfig:
    """One fault of the hand or of the world around it, from ``start`` for ``duration``.

    What each kind does in the loop is :mod:`cybhand_drake.systems.faults`.

    Attributes:
        kind: one of :data:`FAULT_KINDS`: "camera_dropout", "encoder_dropout" (the
            camera's or the encoders' readings freeze at their last values),
            "force_sensor_stuck" (one finger's measured force freezes),
            "force_sensor_zero" (it reads zero), "finger_limp" (one finger's motors
            give no torque), "push" (a force on the object), "mass_change" (the
            object's mass jumps).
        start: when the fault begins [s].
        duration: how long it lasts [s]; None: for good.
        finger: the finger, from 1 in the hand's order (force_sensor_stuck, force_sensor_zero, finger_limp only).
        force: f_W, the force on the object's centre of mass, in W [N] (push only).
        scale: simulated object mass after the jump / before it [-] (mass_change only);
            the rotational inertia scales with it.
    """

    kind: str
    start: float
    duration: float | None = None
    finger: int | None = None
    force: tuple[float, float, float] | None = None
    scale: float | None = None

    def __post_init__(self):
        kind = _choice("kind", self.kind, FAULT_KINDS)
        _finite(f"{kind} start", self.start, nonnegative=True)
        if self.duration is not None:
            _finite(f"{kind} duration", self.duration, positive=True)
        needs = FAULT_SETTINGS[kind]
        for name in ("finger", "force", "scale"):
            given = getattr(self, name) is not None
            if name in needs and not given:
                raise ConfigError(f"a {kind} fault needs {_SETTING_TEXT[name]}")
            if given and name not in needs:
                raise ConfigError(f"{name} is not a setting of a {kind} fault (it takes {('start', 'duration') + needs})")
        if self.finger is not None:
            _count(f"{kind} finger", self.finger, 1, 64)
        if self.force is not None:
            object.__setattr__(self, "force", _finite(f"{kind} force", self.force, size=3))
        if self.scale is not None:
            _finite(f"{kind} scale", self.scale, positive=True)

    @property
    def end(self) -> float:
        """When the fault ends [s]: ``start + duration``, or ∞ for good."""
        return math.inf if self.duration is None else self.start + self.duration

    @classmethod
    def from_dict(cls, data) -> "FaultConfig":
        """Build from a mapping {kind, start, ...}; unknown or missing keys are an error."""
        if not isinstance(data, dict):
            raise ConfigError(f"a fault must be a mapping {{kind, start, ...}}, got {shown(data)}")
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = set(data) - set(known)
        if unknown:
            raise ConfigError(f"unknown key(s) {sorted(unknown, key=str)}; expected {known}")
        missing = [name for name in ("kind", "start") if name not in data]
        if missing:
            raise ConfigError(f"a fault needs {' and '.join(missing)}")
        return cls(**data)


def _faults(value) -> tuple[FaultConfig, ...]:
    """The scenario's ``faults``: a list of fault mappings (or FaultConfigs); None for none."""
    if value is None:
        return ()
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"faults must be a list of faults {{kind, start, ...}}, got {shown(value)}")
    faults = []
    for i, entry in enumerate(value):
        try:
            faults.append(entry if isinstance(entry, FaultConfig) else FaultConfig.from_dict(entry))
        except ConfigError as err:
            raise ConfigError(f"faults[{i}]: {err}") from None
        except (TypeError, ValueError) as err:
            raise ConfigError(f"faults[{i}]: {err}") from None
    return tuple(faults)
