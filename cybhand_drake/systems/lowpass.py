"""The first-order low-pass filters of the sensors, the motors and the object-state filter: their discrete pole."""

from __future__ import annotations

import math

__all__ = ["filter_pole"]


def filter_pole(cutoff_hz: float, period: float) -> float:
    """a = exp(−2π f h): the pole of a first-order low-pass of cut-off f [Hz] sampled every h [s] (0 for f = 0)."""
    return math.exp(-2 * math.pi * cutoff_hz * period) if cutoff_hz > 0 else 0.0
