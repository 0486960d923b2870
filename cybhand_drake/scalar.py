"""Scalar types the systems convert between, and casting of float data into them."""

import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

#: Every LeafSystem here exists in float and AutoDiffXd (for exact linearisation).
SCALARS = [float, AutoDiffXd]


def values_of(x):
    """The float values of a scalar or array of any scalar type (AutoDiffXd derivatives dropped)."""
    if isinstance(x, AutoDiffXd):
        return x.value()
    if isinstance(x, np.ndarray) and x.dtype != object:
        return x
    if np.ndim(x) == 0:
        return float(x)
    return np.vectorize(lambda s: s.value() if isinstance(s, AutoDiffXd) else s, otypes=[float])(x)


def as_scalar(values, T):
    """``values`` as an array of scalar type T (float64, or object array of AutoDiffXd)."""
    if T is float:
        return np.asarray(values, dtype=float)
    return np.array([v if isinstance(v, AutoDiffXd) else AutoDiffXd(float(v)) for v in np.ravel(values)], dtype=object).reshape(np.shape(values))


def elements(a) -> list:
    """The entries of a 1-D array as a list of scalars: Python floats for a float array.

    Arithmetic on Python floats costs a fraction of that on numpy scalars, and the same
    expression then serves AutoDiffXd entries unchanged.
    """
    return a.tolist() if isinstance(a, np.ndarray) else list(a)


def sqrt(s):
    """√s of a float or an AutoDiffXd."""
    return math.sqrt(s) if isinstance(s, float) else np.sqrt(s)
