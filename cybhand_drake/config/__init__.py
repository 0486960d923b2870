"""Every parameter of a scenario, in one place.

Frozen dataclasses, validated on construction, loadable from and savable to YAML or
JSON. A scenario is the plant, the grasp, the reference trajectory, the controller
gains and the simulation settings; the geometry, masses and joint limits are not here:
they live in the SDF models (``sdf/``). The sections live by concern, and every name is
importable from here:

- :mod:`cybhand_drake.config.loop`: the plant, the grasp, the gains, the trajectory, the simulation;
- :mod:`cybhand_drake.config.realism`: the plant errors, the sensing, the actuation, the faults;
- :mod:`cybhand_drake.config.learning`: the training patterns and the training;
- :mod:`cybhand_drake.config.checks`: the checks they share;
- here: the scenario that holds them, and its files.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cybhand_drake.atomic import write_text
from cybhand_drake.config.checks import SEED_LIMIT, _Serialisable, _choice, _count
from cybhand_drake.config.learning import ARCHITECTURES, FEATURE_SETS, OPTIMISERS, PatternConfig, TrainingConfig
from cybhand_drake.config.loop import (CONTACT_APPROXIMATIONS, PAPER_AMPLITUDE, SQUEEZES, GainsConfig, GraspConfig, PlantConfig,
                                       SimulationConfig, TrajectoryConfig)
from cybhand_drake.config.realism import (CAMERA_SOURCES, FAULT_KINDS, FAULT_SETTINGS, FILTER_KINEMATICS, POSE_SOURCES, ActuationConfig,
                                          FaultConfig, SensingConfig, UncertaintyConfig, _faults)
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
    "FAULT_SETTINGS",
    "CONTACT_APPROXIMATIONS",
    "CONTROLLERS",
    "SQUEEZES",
    "POSE_SOURCES",
    "CAMERA_SOURCES",
    "FILTER_KINEMATICS",
    "FEATURE_SETS",
    "ARCHITECTURES",
    "OPTIMISERS",
    "SEED_LIMIT",
    "load_scenario",
    "read_yaml",
]


#: The inverse-Jacobian mappers a scenario's ``controller`` takes: the exact κ_h⁻¹, damped least squares, the network.
CONTROLLERS = ("analytic", "dls", "neural")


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
        actuation = self.actuation
        if self.uncertainty.joint_compliance > 0 and not (actuation.delay_steps or self.control_steps > 1 or actuation.bandwidth_hz):
            raise ConfigError("uncertainty.joint_compliance needs torques that the motors deliver after the reading (actuation.delay_steps, "
                              "a control period longer than the plant step, or actuation.bandwidth_hz): its encoders read the link's lag")  # fmt: skip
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
