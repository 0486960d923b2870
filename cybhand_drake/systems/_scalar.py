"""Scalar types the systems convert between, and casting of float data into them."""

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

#: Every LeafSystem here exists in float and AutoDiffXd (for exact linearisation).
SCALARS = [float, AutoDiffXd]


def as_scalar(values, T):
    """``values`` as an array of scalar type T (float64, or object array of AutoDiffXd)."""
    if T is float:
        return np.asarray(values, dtype=float)
    return np.array([v if isinstance(v, AutoDiffXd) else AutoDiffXd(float(v)) for v in np.ravel(values)], dtype=object).reshape(np.shape(values))
