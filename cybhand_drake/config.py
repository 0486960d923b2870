"""Every parameter of a scenario, in one place.

Frozen dataclasses, validated on construction, loadable from and savable to YAML or
JSON. A scenario is the plant, the grasp, the reference trajectory, the controller
gains and the simulation settings; the geometry, masses and joint limits are not here:
they live in the SDF models (``sdf/``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cybhand_drake.atomic import write_text
from cybhand_drake.errors import ConfigError, shown
from cybhand_drake.shipped import scenario_path

__all__ = [
    "PlantConfig",
    "GraspConfig",
    "GainsConfig",
    "TrajectoryConfig",
    "SimulationConfig",
    "UncertaintyConfig",
    "SensingConfig",
    "ActuationConfig",
    "FaultConfig",
    "ScenarioConfig",
    "PatternConfig",
    "TrainingConfig",
    "PAPER_AMPLITUDE",
    "FAULT_KINDS",
    "load_scenario",
    "read_yaml",
]

#: The paper's case (section 6.1): 10 mm along y and 5 mm along z [m, m, m, rad, rad, rad].
PAPER_AMPLITUDE = (0.0, 0.010, 0.005, 0.0, 0.0, 0.0)

#: Drake's discrete contact approximations that :attr:`PlantConfig.contact_approximation` takes.
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")
#: The inverse-Jacobian mappers a scenario's ``controller`` takes: the exact κ_h⁻¹, damped least squares, the network.
CONTROLLERS = ("analytic", "dls", "neural")
#: The squeeze laws of :attr:`GraspConfig.squeeze`.
SQUEEZES = ("balanced", "fixed")
#: Where the controller's object pose comes from (:attr:`SensingConfig.object_pose_source`).
POSE_SOURCES = ("true", "camera", "fingertips", "filter")
#: Pose sources that take camera frames.
CAMERA_SOURCES = ("camera", "filter")
#: The network's state features (:attr:`TrainingConfig.features`; :mod:`cybhand_drake.network`).
FEATURE_SETS = ("joint", "eq14")
#: The network's architectures (:attr:`TrainingConfig.architecture`).
ARCHITECTURES = ("bilinear", "mlp")
#: The training's optimisers (:attr:`TrainingConfig.optimiser`).
OPTIMISERS = ("adam", "sgd")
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


#: Seeds are whole numbers in [0, SEED_LIMIT) (what every random generator used here takes).
SEED_LIMIT = 2**32


def _is_number(value) -> bool:
    """A real number (int, float, numpy scalar), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _finite(name: str, values, *, positive: bool = False, nonnegative: bool = False, size=None):
    """Check a number (``size`` None) or a list of ``size`` numbers.

    Returns:
        the float, or the tuple of floats.

    Raises:
        ConfigError: not a number (a string, a bool, a mapping, None, ...), a list of
            another length, not finite or too large for a float, or out of sign.
    """
    if size is None:
        if not _is_number(values):
            raise ConfigError(f"{name} must be a number, got {shown(values)}")
        items = (values,)
    else:
        is_list = isinstance(values, (list, tuple)) or (isinstance(values, np.ndarray) and values.ndim == 1)
        if not is_list or not all(_is_number(v) for v in values):
            raise ConfigError(f"{name} must be a list of {size} numbers, got {shown(values)}")
        if len(values) != size:
            raise ConfigError(f"{name} needs {size} values, got {len(values)}")
        items = tuple(values)
    floats = []
    for v in items:
        try:
            v = float(v)
        except OverflowError:
            raise ConfigError(f"{name} is too large, got {shown(v)}") from None
        if not math.isfinite(v):
            raise ConfigError(f"{name} must be finite, got {v}")
        if positive and v <= 0:
            raise ConfigError(f"{name} must be positive, got {v}")
        if nonnegative and v < 0:
            raise ConfigError(f"{name} must not be negative, got {v}")
        floats.append(v)
    return floats[0] if size is None else tuple(floats)


def _count(name: str, value, low: int, high: int | None = None) -> int:
    """Check a whole number in [low, high] (no upper bound when ``high`` is None)."""
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name} must be a whole number, got {shown(value)}")
    if value < low or (high is not None and value > high):
        raise ConfigError(f"{name} must be in [{low}, {'∞' if high is None else high}], got {shown(value)}")
    return int(value)


def _choice(name: str, value, allowed: tuple[str, ...]) -> str:
    """Check one of the names in ``allowed``."""
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(f"{name} must be one of {allowed}, got {shown(value)}")
    return value


class _Serialisable:
    """Mixin of the top-level configurations: conversion to plain data."""

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists for tuples), suitable for JSON or YAML."""
        return json.loads(json.dumps(dataclasses.asdict(self)))


@dataclass(frozen=True)
class PlantConfig:
    """The simulated plant.

    Attributes:
        time_step: discrete plant period [s].
        contact_approximation: Drake's discrete contact solver ("sap", "lagged", "similar").
        stiction_tolerance: regularised-friction slip speed below which friction is static [m/s].
    """

    time_step: float = 1e-3
    contact_approximation: str = "sap"
    stiction_tolerance: float = 1e-4

    def __post_init__(self):
        _finite("plant.time_step", self.time_step, positive=True)
        _finite("plant.stiction_tolerance", self.stiction_tolerance, positive=True)
        if self.time_step > 0.01:
            raise ConfigError(f"plant.time_step {self.time_step} s is too coarse for contact (at most 0.01 s)")
        _choice("plant.contact_approximation", self.contact_approximation, CONTACT_APPROXIMATIONS)


@dataclass(frozen=True)
class GraspConfig:
    """The grasp the hand starts in.

    Attributes:
        hand: a shipped hand's name (``cybhand hands`` lists them) or the path of a hand
            description, its ``hand.yaml`` or the folder holding it (:mod:`cybhand_drake.hands`).
        object: an object name (an SDF in ``sdf/objects/``), a path to an SDF file, or a
            value: ``sphere:DIAMETER[:MASS]`` or ``box:X,Y,Z[:MASS]`` [m, kg], made from the
            shipped object of that shape (its density when no mass is given).
        object_position: p_WO, the object's centre of mass at rest in the world frame [m];
            None: the hand description's, or the planned one where the description
            gives none (:mod:`cybhand_drake.grasp_planner`).
        contact_elevation: angle of every contact normal above the object's horizontal
            mid-plane [rad]; negative puts the fingertips below the equator, so that the
            squeeze's normals help carry the weight. None: the hand description's (or planned).
        squeeze_force: commanded internal (grasp) force per finger along its contact
            normal [N]; this is φ_cd of Eq. 11. Under ``squeeze: balanced``, the squeeze of a
            grasp whose normals cannot carry the weight, and the one the planner balances
            its grasps for.
        squeeze: ``balanced``: the squeeze at which the grasp's rest forces
            G⁺F_g + P_η(−S n) lean least from the contact normals: where the normals can carry the object's weight no contact then carries a
            steady tangential load (which regularised friction turns into creep); it is
            s_b m, and follows the identified mass. Where they cannot (a box's side
            faces), ``squeeze_force`` (:func:`~cybhand_drake.grasp_planner.squeeze_balance`).
            ``fixed``: ``squeeze_force`` always. One of :data:`SQUEEZES`.
        joint_guess: one finger's joint angles, palm to tip, that seed the grasp inverse
            kinematics of every finger (a finger of fewer joints takes the last of them)
            [rad]; None: the hand description's.
        singular_sigma: a finger Jacobian whose smallest singular value falls below this
            is called singular [m/rad]: the grasp and every reach check along the
            trajectory refuse a finger closer to a singular posture.
    """

    hand: str = "cybhand"
    object: str = "sphere"
    object_position: tuple[float, float, float] | None = None
    contact_elevation: float | None = None
    squeeze_force: float = 2.0
    squeeze: str = "balanced"
    joint_guess: tuple[float, ...] | None = None
    singular_sigma: float = 2e-3

    def __post_init__(self):
        if not isinstance(self.hand, str) or not self.hand or "\0" in self.hand:
            raise ConfigError(f"grasp.hand must be a hand name or a hand.yaml path, got {shown(self.hand)}")
        if not isinstance(self.object, str) or not self.object or "\0" in self.object:
            raise ConfigError(f"grasp.object must be an object name or an SDF path, got {shown(self.object)}")
        if self.object_position is not None:
            object.__setattr__(self, "object_position", _finite("grasp.object_position", self.object_position, size=3))
        if self.joint_guess is not None:
            if not isinstance(self.joint_guess, (list, tuple)) or len(self.joint_guess) < 3:
                raise ConfigError(f"grasp.joint_guess must be a list of a finger's joint angles, got {shown(self.joint_guess)}")
            object.__setattr__(self, "joint_guess", _finite("grasp.joint_guess", self.joint_guess, size=len(self.joint_guess)))
        if self.contact_elevation is not None:
            _finite("grasp.contact_elevation", self.contact_elevation)
            if abs(self.contact_elevation) >= math.pi / 2:
                raise ConfigError("grasp.contact_elevation must lie strictly between -pi/2 and pi/2")
        _finite("grasp.squeeze_force", self.squeeze_force, positive=True)
        _choice("grasp.squeeze", self.squeeze, SQUEEZES)
        _finite("grasp.singular_sigma", self.singular_sigma, positive=True)


@dataclass(frozen=True)
class GainsConfig:
    """Gains of the Cartesian PID computed-torque law (Eq. 11).

    The object-space PID acts at the acceleration level on u = (p_WO, θ) where θ is
    the object's rotation error vector, so the six-axis gains are

    Attributes:
        kp: proportional gain per axis (x, y, z, roll, pitch, yaw) [s⁻²].
        kd: derivative gain per axis [s⁻¹].
        ki: integral gain per axis [s⁻³].
        force_integral_gain: Z_i, the integral gain on the internal-force error [s⁻¹].
        dls_singular_threshold: ε, smallest singular value of a finger Jacobian below
            which the damped least-squares inverse starts damping [m/rad].
        dls_max_damping: λ_max, the damping reached at a singular finger [m/rad].
        null_space_kp: stiffness of a redundant finger's (more than three joints) motion in
            the null space of its Jacobian, towards the grasp's posture [s⁻²].
        null_space_kd: its damping [s⁻¹].
        hold_stiffness: k_h of the hold term, which pushes each contact back along the
            object's surface towards its place in the grasp so that creep under
            regularised friction does not accumulate
            (:func:`~cybhand_drake.grasp_math.hold_force`); 0 leaves it out [N/m].
    """

    kp: tuple[float, ...] = (1.0e4,) * 6
    kd: tuple[float, ...] = (200.0,) * 6
    ki: tuple[float, ...] = (2.0e4,) * 6
    force_integral_gain: float = 20.0
    dls_singular_threshold: float = 0.01
    dls_max_damping: float = 0.005
    null_space_kp: float = 100.0
    null_space_kd: float = 20.0
    hold_stiffness: float = 0.0

    def __post_init__(self):
        for name in ("kp", "kd", "ki"):
            value = getattr(self, name)
            if _is_number(value):
                value = (value,) * 6
            object.__setattr__(self, name, _finite(f"gains.{name}", value, nonnegative=True, size=6))
        _finite("gains.force_integral_gain", self.force_integral_gain, nonnegative=True)
        _finite("gains.dls_singular_threshold", self.dls_singular_threshold, positive=True)
        _finite("gains.dls_max_damping", self.dls_max_damping, positive=True)
        _finite("gains.null_space_kp", self.null_space_kp, nonnegative=True)
        _finite("gains.null_space_kd", self.null_space_kd, nonnegative=True)
        _finite("gains.hold_stiffness", self.hold_stiffness, nonnegative=True)


@dataclass(frozen=True)
class TrajectoryConfig:
    """A sinusoidal object trajectory about the initial grasp pose.

    u(t) = u_0 + amplitude · sin(2π t / period + phase), with u = (x, y, z, roll,
    pitch, yaw) and u_0 the pose at rest.

    Attributes:
        amplitude: per-axis amplitude (x, y, z [m], roll, pitch, yaw [rad]).
        period: period of the sinusoid [s].
        phase: phase at t = 0 [rad].
    """

    amplitude: tuple[float, ...] = PAPER_AMPLITUDE
    period: float = 5.0
    phase: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _finite("trajectory.amplitude", self.amplitude, size=6))
        _finite("trajectory.period", self.period, positive=True)
        _finite("trajectory.phase", self.phase)


@dataclass(frozen=True)
class SimulationConfig:
    """How long to simulate, what to log and when to give up.

    Attributes:
        duration: simulated time [s].
        settle_s: start-up time left out of the error metrics [s].
        log_period: sampling period of the logs [s].
        drop_distance: object position error beyond which the object counts as
            dropped and the run stops [m].
        min_contacts: fewer active fingertip contacts than this also count as a drop (on a
            hand of fewer fingers, fewer than all of them).
    """

    duration: float = 5.0
    settle_s: float = 0.5
    log_period: float = 0.005
    drop_distance: float = 0.005
    min_contacts: int = 3

    def __post_init__(self):
        _finite("simulation.duration", self.duration, positive=True)
        _finite("simulation.settle_s", self.settle_s, nonnegative=True)
        _finite("simulation.log_period", self.log_period, positive=True)
        _finite("simulation.drop_distance", self.drop_distance, positive=True)
        _count("simulation.min_contacts", self.min_contacts, 1, 64)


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
    """

    object_mass_scale: float = 1.0
    object_inertia_scale: float = 1.0
    object_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction_scale: float = 1.0
    joint_damping_scale: float = 1.0
    joint_coulomb_friction: float = 0.0
    link_length_error: float | tuple[float, ...] = 0.0
    joint_offset_error: float = 0.0

    def __post_init__(self):
        for name in ("object_mass_scale", "object_inertia_scale", "friction_scale"):
            _finite(f"uncertainty.{name}", getattr(self, name), positive=True)
        _finite("uncertainty.joint_damping_scale", self.joint_damping_scale, nonnegative=True)
        _finite("uncertainty.joint_coulomb_friction", self.joint_coulomb_friction, nonnegative=True)
        _finite("uncertainty.joint_offset_error", self.joint_offset_error, nonnegative=True)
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
        return self != UncertaintyConfig(joint_offset_error=self.joint_offset_error)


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

    def __post_init__(self):
        _finite("sensing.camera_fusion_hz", self.camera_fusion_hz, positive=True)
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


@dataclass(frozen=True)
class ScenarioConfig(_Serialisable):
    """A complete, reproducible scenario.

    Attributes:
        controller: which inverse-Jacobian mapper drives Eq. 11 ("analytic": exact
            κ_h⁻¹; "dls": singularity-robust damped least squares; "neural": a
            trained network, see :mod:`cybhand_drake.network`).
        checkpoint: the network checkpoint of the "neural" controller; None for the
            one the package ships.
        calibration: a kinematic calibration of the hand (``cybhand calibrate``'s YAML,
            :mod:`cybhand_drake.calibration`): the controller's model takes its link
            lengths, and its encoder readings its zero offsets; None: the SDF's model.
        faults: what goes wrong during the run (:class:`FaultConfig`); none by default.
        seed: seed for every random draw the scenario makes.
        noise_seed: seed of the sensors' noise and the run's random sources alone; None
            (the default): ``seed``. The hand's own draws (its link lengths, encoder
            offsets and plant errors) keep ``seed``: the same hand, other noise, as a
            second session on one hand (``cybhand collect`` gives each of its episodes one).
    """

    controller: str = "analytic"
    checkpoint: str | None = None
    calibration: str | None = None
    plant: PlantConfig = field(default_factory=PlantConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    gains: GainsConfig = field(default_factory=GainsConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    actuation: ActuationConfig = field(default_factory=ActuationConfig)
    faults: tuple[FaultConfig, ...] = ()
    seed: int = 0
    noise_seed: int | None = None

    def __post_init__(self):
        _choice("controller", self.controller, CONTROLLERS)
        if self.checkpoint is not None and (not isinstance(self.checkpoint, str) or not self.checkpoint or "\0" in self.checkpoint):
            raise ConfigError(f"checkpoint must be a file path or null, got {shown(self.checkpoint)}")
        if self.calibration is not None and (not isinstance(self.calibration, str) or not self.calibration or "\0" in self.calibration):
            raise ConfigError(f"calibration must be a file path or null, got {shown(self.calibration)}")
        _count("seed", self.seed, 0, SEED_LIMIT - 1)
        if self.noise_seed is not None:
            _count("noise_seed", self.noise_seed, 0, SEED_LIMIT - 1)
        for name, section in _SECTIONS.items():
            if not isinstance(getattr(self, name), section):
                raise ConfigError(f"{name} must be a {section.__name__}, got {shown(getattr(self, name))}")
        steps = self.control_steps
        if abs(steps * self.plant.time_step - self.control_period) > 1e-9 * self.control_period:
            raise ConfigError(
                f"actuation.control_period {self.control_period} s is not a whole multiple of the plant step "
                f"{self.plant.time_step} s"
            )
        if self.sensing.object_pose_source in CAMERA_SOURCES:
            frame = 1.0 / self.sensing.camera_rate_hz
            steps = frame / self.plant.time_step
            if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
                raise ConfigError(
                    f"sensing.camera_rate_hz {self.sensing.camera_rate_hz}: a frame period of {frame:g} s is not a whole "
                    f"number of plant steps ({self.plant.time_step} s)"
                )
            frames = self.sensing.camera_latency_s / frame
            if abs(frames - round(frames)) > 1e-6:
                raise ConfigError(
                    f"sensing.camera_latency_s {self.sensing.camera_latency_s} s is not a whole number of camera frames "
                    f"({frame:g} s)"
                )
        object.__setattr__(self, "faults", _faults(self.faults))
        self._check_faults()

    def _check_faults(self) -> None:
        """Refuse faults of sensors the scenario does not have, and more than one push."""
        encoders = self.sensing.encoders or self.uncertainty.joint_offset_error > 0
        for i, fault in enumerate(self.faults):
            if fault.kind == "camera_dropout" and self.sensing.object_pose_source not in CAMERA_SOURCES:
                raise ConfigError(
                    f"faults[{i}]: a camera_dropout needs a camera, but sensing.object_pose_source is "
                    f"{self.sensing.object_pose_source!r}"
                )
            if fault.kind == "encoder_dropout" and not encoders:
                raise ConfigError(
                    f"faults[{i}]: an encoder_dropout needs encoders (sensing.joint_angle_noise, joint_angle_resolution, "
                    "velocity_filter_hz or uncertainty.joint_offset_error), and this scenario senses the true joint angles"
                )
        if sum(fault.kind == "push" for fault in self.faults) > 1:
            raise ConfigError("faults: at most one push (the plant has one applied-force input)")

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists for tuples); a fault lists only the settings it has."""
        data = super().to_dict()
        data["faults"] = [{k: v for k, v in fault.items() if v is not None} for fault in data["faults"]]
        return data

    @property
    def control_period(self) -> float:
        """Period of the controller, mapper and sensors [s]: the actuation's, or the plant step."""
        period = self.actuation.control_period
        return self.plant.time_step if period is None else period

    @property
    def control_steps(self) -> int:
        """Plant steps per control period."""
        return max(1, round(self.control_period / self.plant.time_step))

    @property
    def sensor_seed(self) -> int:
        """The seed of the sensors' noise and the run's random sources: ``noise_seed``, or ``seed``."""
        return self.seed if self.noise_seed is None else self.noise_seed

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ScenarioConfig":
        """Build from a nested dict; unknown keys are an error."""
        if not isinstance(data, dict):
            raise ConfigError(f"a scenario must be a mapping of sections, got {shown(data)}")
        sections = {f.name: f.type for f in dataclasses.fields(cls)}
        kwargs = {}
        for key, value in data.items():
            if key not in sections:
                raise ConfigError(f"unknown scenario key {shown(key)}; expected one of {sorted(sections)}")
            sub = _SECTIONS.get(key)
            if key == "faults":
                kwargs[key] = _faults(value)
                continue
            if sub is None:
                kwargs[key] = value
                continue
            if not isinstance(value, dict):
                raise ConfigError(f"section {key!r} must be a mapping, got {shown(value)}")
            known = {f.name for f in dataclasses.fields(sub)}
            unknown = set(value) - known
            if unknown:
                raise ConfigError(f"unknown key(s) {sorted(unknown, key=str)} in section {key!r}; expected {sorted(known)}")
            try:
                kwargs[key] = sub(**value)
            except (TypeError, ValueError) as err:
                raise ConfigError(f"section {key!r}: {err}") from None
        return cls(**kwargs)

    def save(self, path: str | Path) -> None:
        """Write as YAML (``.yaml``/``.yml``) or JSON (anything else)."""
        path = Path(path)
        text = yaml.safe_dump(self.to_dict(), sort_keys=False) if path.suffix in (".yaml", ".yml") else json.dumps(
            self.to_dict(), indent=2
        )
        write_text(path, text)


@dataclass(frozen=True)
class PatternConfig(_Serialisable):
    """Training patterns for the neural mapper (:mod:`cybhand_drake.learning.patterns`).

    The object moves about the grasp at rest along random trajectories inside a
    range; a pose offset δu = (δp [m], δr [rad]) is inside the range when
    ‖(δp / max_translation, δr / max_rotation)‖ ≤ 1.

    Attributes:
        trajectories: number of object trajectories the conventional inverse
            Jacobian drives the hand along.
        sinusoid_fraction: share of them that are sinusoids on a random axis; the
            rest are smooth displacements to a random pose and back.
        configurations: grasp configurations sampled directly (random pose in the
            range, finger inverse kinematics, random small motion), a second source.
        time_step: Δt between patterns along a trajectory [s] (the paper: 500
            patterns over 5 s, 0.01 s).
        max_translation: translation range [m]; max_rotation: rotation range [rad].
        period_range: (shortest, longest) trajectory period [s].
    """

    trajectories: int = 120
    sinusoid_fraction: float = 0.7
    configurations: int = 10000
    time_step: float = 0.01
    max_translation: float = 0.015
    max_rotation: float = 0.1
    period_range: tuple[float, float] = (2.0, 10.0)

    def __post_init__(self):
        if _count("patterns.trajectories", self.trajectories, 0) + _count("patterns.configurations", self.configurations, 0) == 0:
            raise ConfigError("patterns need trajectories or configurations (counts ≥ 0, not both zero)")
        if not 0.0 <= _finite("patterns.sinusoid_fraction", self.sinusoid_fraction) <= 1.0:
            raise ConfigError(f"patterns.sinusoid_fraction must be in [0, 1], got {self.sinusoid_fraction}")
        _finite("patterns.time_step", self.time_step, positive=True)
        _finite("patterns.max_translation", self.max_translation, positive=True)
        _finite("patterns.max_rotation", self.max_rotation, positive=True)
        lo, hi = _finite("patterns.period_range", self.period_range, positive=True, size=2)
        if lo > hi or lo < 10 * self.time_step:
            raise ConfigError(f"patterns.period_range must be increasing and ≥ 10 time steps, got {(lo, hi)}")
        object.__setattr__(self, "period_range", (lo, hi))

    @property
    def range_scale(self) -> np.ndarray:
        """(6,) the range on each pose coordinate: max_translation thrice [m], max_rotation thrice [rad]."""
        return np.r_[np.full(3, self.max_translation), np.full(3, self.max_rotation)]


@dataclass(frozen=True)
class TrainingConfig(_Serialisable):
    """A network and how it is trained (:mod:`cybhand_drake.learning.training`).

    Two presets: :meth:`paper` (the paper's network: 18 inputs, two hidden layers
    of 50, 12 outputs, back-propagation with momentum 0.75 on the MSE of Eq. 15)
    and the default (a bilinear network ΔΘ = N(Θ) Δu, Adam, early stopping).

    Attributes:
        features: "joint" (Θ, Δu: 18 inputs) or "eq14" (u, Δu, ΔΘ_{k−1}: 24 inputs).
        architecture: "mlp" (ΔΘ = f(features)) or "bilinear" (ΔΘ = g(state features) Δu).
        hidden: widths of the hidden (tanh) layers.
        optimiser: "adam" or "sgd" (with momentum).
        learning_rate, momentum: optimiser parameters (momentum for "sgd" only).
        batch_size: patterns per gradient step.
        max_epochs: epochs at most; patience: epochs without a better validation
            error before stopping (0: never stop early).
        validation_fraction: share of trajectories held out for validation.
        time_limit_s: wall-clock budget of training [s] (0: none; a budget makes the
            result depend on the machine's speed, so the presets have none).
    """

    features: str = "joint"
    architecture: str = "bilinear"
    hidden: tuple[int, ...] = (64, 64)
    optimiser: str = "adam"
    learning_rate: float = 3e-3
    momentum: float = 0.0
    batch_size: int = 256
    max_epochs: int = 200
    patience: int = 30
    validation_fraction: float = 0.1
    time_limit_s: float = 0.0

    @classmethod
    def paper(cls) -> "TrainingConfig":
        """The paper's network and learning rule (Eq. 32–33, momentum α = 0.75)."""
        return cls(
            architecture="mlp", hidden=(50, 50), optimiser="sgd", learning_rate=0.02, momentum=0.75,
            batch_size=32, max_epochs=60, patience=0,
        )

    def __post_init__(self):
        _choice("training.features", self.features, FEATURE_SETS)
        _choice("training.architecture", self.architecture, ARCHITECTURES)
        _choice("training.optimiser", self.optimiser, OPTIMISERS)
        widths = [self.hidden] if _is_number(self.hidden) else self.hidden
        if not isinstance(widths, (list, tuple)) or not widths:
            raise ConfigError(f"training.hidden needs at least one positive layer width, got {shown(self.hidden)}")
        object.__setattr__(self, "hidden", tuple(_count("training.hidden", h, 1) for h in widths))
        _finite("training.learning_rate", self.learning_rate, positive=True)
        _finite("training.momentum", self.momentum, nonnegative=True)
        _finite("training.time_limit_s", self.time_limit_s, nonnegative=True)
        _count("training.batch_size", self.batch_size, 1)
        _count("training.max_epochs", self.max_epochs, 1)
        _count("training.patience", self.patience, 0)
        if not 0.0 < _finite("training.validation_fraction", self.validation_fraction) < 0.5:
            raise ConfigError(f"training.validation_fraction must be in (0, 0.5), got {self.validation_fraction}")


_SECTIONS = {
    "plant": PlantConfig,
    "grasp": GraspConfig,
    "gains": GainsConfig,
    "trajectory": TrajectoryConfig,
    "simulation": SimulationConfig,
    "uncertainty": UncertaintyConfig,
    "sensing": SensingConfig,
    "actuation": ActuationConfig,
}


def read_yaml(path: str | Path, what: str):
    """The data of a YAML or JSON file, or a one-line error naming ``what`` the file was meant to be.

    Args:
        what: "config file", "study file", … (the start of every message).

    Raises:
        ConfigError: the file is missing or unreadable, not UTF-8, not YAML/JSON, or nested too deeply.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} not found: {path}")
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(f"cannot read {what} {path}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {path} is not valid YAML/JSON: not UTF-8 text") from None
    except RecursionError:
        raise ConfigError(f"{what} {path} is nested too deeply") from None
    except yaml.YAMLError as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"{what} {path} is not valid YAML/JSON: {first}") from None


#: How many scenario files a chain of ``base:`` keys may pass through.
BASE_DEPTH = 8


def load_scenario(path: str | Path) -> ScenarioConfig:
    """Read a scenario from a YAML or JSON file.

    A file may name another scenario as ``base: NAME_OR_FILE`` (a shipped name, or a
    path relative to the file's folder): its own settings then go over the base's,
    section by section (a list, such as ``faults``, replaces the base's whole).

    Raises:
        ConfigError: the file is missing, unparsable, or holds invalid values, or its
            bases are missing or go round in a circle.
    """
    return ScenarioConfig.from_dict(_scenario_data(Path(path), ()))


def _scenario_data(path: Path, chain: tuple) -> dict:
    data = read_yaml(path, "config file")
    data = {} if data is None else data
    if not isinstance(data, dict) or "base" not in data:
        return data
    data = dict(data)
    base = data.pop("base")
    if not isinstance(base, str) or not base or "\0" in base:
        raise ConfigError(f"{path}: base must be a scenario name or file, got {shown(base)}")
    relative = path.parent / base
    base_path = relative if relative.suffix in (".yaml", ".yml", ".json") and relative.is_file() else scenario_path(base)
    if len(chain) >= BASE_DEPTH or base_path.resolve() in chain:
        raise ConfigError(f"{path}: its bases go round in a circle or deeper than {BASE_DEPTH} files")
    return _merged(_scenario_data(base_path, chain + (path.resolve(),)), data)


def _merged(base, over):
    """``over``'s settings over ``base``'s, dictionaries merged key by key."""
    if not isinstance(base, dict) or not isinstance(over, dict):
        return over
    out = dict(base)
    for key, value in over.items():
        out[key] = _merged(base.get(key), value)
    return out
