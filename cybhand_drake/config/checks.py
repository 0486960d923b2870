"""The checks every configuration section runs on its values, and the conversion of a scenario to plain data."""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from typing import Any

import numpy as np

from cybhand_drake.errors import ConfigError, shown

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
