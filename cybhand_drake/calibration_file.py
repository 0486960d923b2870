"""A hand's kinematic calibration as a file: what the controller's model reads of it.

``cybhand calibrate`` (:mod:`cybhand_drake.calibration`, which makes the calibration
from a collect's logs) writes it; a scenario's ``calibration`` gives it to the
controller's model, which takes its link lengths (:func:`model_uncertainty`), while its
encoder zeros come off the readings (:func:`encoder_zero`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from cybhand_drake.atomic import write_text
from cybhand_drake.config import ScenarioConfig, UncertaintyConfig, read_yaml
from cybhand_drake.errors import ConfigError, shown
from cybhand_drake.hands import DEFAULT_HAND, load_hand
from cybhand_drake.models import model_digest

__all__ = ["Calibration", "encoder_zero", "load_calibration", "model_uncertainty"]


@dataclass(frozen=True)
class Calibration:
    """Identified kinematics of a hand, and how well the data determined them.

    For a hand of F fingers, n joints and L link lengths (:func:`~cybhand_drake.models.link_lengths`):

    Attributes:
        link_length_error: (L,) relative errors of the SDF's link lengths, finger by
            finger, each finger's fingertip sphere last [-] (as ``uncertainty.link_length_error``).
        link_length_sd: (L,) their standard deviations from the fit [-].
        joint_offset: (n,) encoder zero offsets, in the hand's joint order [rad].
        joint_offset_sd: (n,) their standard deviations [rad].
        residual_rms_m: (F,) RMS residual distance per finger after the fit [m].
        nominal_residual_rms_m: (F,) the same with the SDF's kinematics [m].
        link_names: (L,) what each link length is (:func:`~cybhand_drake.calibration.parameter_names`);
        joint_names: (n,) the joints.
        frames: camera frames used.
        model: the SDF digests of the hand and object it was made for (:func:`~cybhand_drake.models.model_digest`).
        object: the object's name; source: the collect folder it came from.
    """

    link_length_error: tuple
    link_length_sd: tuple
    joint_offset: tuple
    joint_offset_sd: tuple
    residual_rms_m: tuple
    nominal_residual_rms_m: tuple
    link_names: tuple
    joint_names: tuple
    frames: int
    model: dict
    object: str
    source: str

    def save(self, path) -> Path:
        """Write the calibration as YAML (atomically)."""
        data = {k: ([x if isinstance(x, str) else float(x) for x in v] if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}  # fmt: skip
        data["frames"] = int(self.frames)
        return write_text(path, "# Kinematic calibration of the hand (cybhand calibrate).\n" + yaml.safe_dump(data, sort_keys=False))


def load_calibration(path, object_name: str | None = None, hand: str = DEFAULT_HAND) -> Calibration:
    """Read a calibration file and check it is for this hand (and ``object_name``'s object).

    Raises:
        ConfigError: the file is missing or malformed, or made for another hand or object.
    """
    data = read_yaml(path, "calibration file")
    fields = [f.name for f in dataclasses.fields(Calibration)]
    if not isinstance(data, dict) or sorted(data) != sorted(fields):
        raise ConfigError(f"calibration file {path} is not a calibration (it needs the keys {fields})")
    names = {key: data[key] for key in ("link_names", "joint_names")}
    for key, values in names.items():
        if not isinstance(values, list) or not values or not all(isinstance(v, str) for v in values):
            raise ConfigError(f"calibration file {path}: {key} must be a list of names, got {shown(values)}")
        data[key] = tuple(values)
    fingers = len(load_hand(hand).fingers)
    sizes = {"link_length_error": len(names["link_names"]), "link_length_sd": len(names["link_names"]),
             "joint_offset": len(names["joint_names"]), "joint_offset_sd": len(names["joint_names"]),
             "residual_rms_m": fingers, "nominal_residual_rms_m": fingers}  # fmt: skip
    for key, size in sizes.items():
        values = data[key]
        if not isinstance(values, list) or len(values) != size or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
        ):
            raise ConfigError(f"calibration file {path}: {key} must be {size} finite numbers, got {shown(values)}")
        data[key] = tuple(float(v) for v in values)
    if any(not -0.5 < e < 0.5 for e in data["link_length_error"]):
        raise ConfigError(f"calibration file {path}: link_length_error values must lie in (-0.5, 0.5)")
    if not isinstance(data["object"], str) or not isinstance(data["model"], dict):
        raise ConfigError(f"calibration file {path}: object must be a name and model the SDF digests")
    name = data["object"] if object_name is None else object_name
    if data["model"] != model_digest(name, hand) or (object_name is not None and object_name != data["object"]):
        raise ConfigError(f"calibration file {path} was made for another hand or object (its model digests differ from {name!r}'s)")
    return Calibration(**data)


def model_uncertainty(calibration: Calibration) -> UncertaintyConfig:
    """The SDF change that makes the controller's model of a calibration: its link lengths, nothing else."""
    return UncertaintyConfig(link_length_error=tuple(calibration.link_length_error))


def encoder_zero(config: ScenarioConfig, joints: int) -> np.ndarray:
    """(n,) what the controller takes off the encoder readings of a hand of n joints [rad]: a calibration's offsets, else zero.

    Raises:
        ConfigError: a calibration of another number of joints.
    """
    if config.calibration is None:
        return np.zeros(joints)
    offsets = np.asarray(load_calibration(config.calibration, config.grasp.object, config.grasp.hand).joint_offset)
    if len(offsets) != joints:
        raise ConfigError(f"calibration file {config.calibration} has {len(offsets)} joint offsets; the hand has {joints} joints")
    return offsets
