"""Small linear algebra of the kernels: 3-vectors as tuples (no allocation), 3 × 3 matrices as arrays, a pivoting solve, rotations and quaternions."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["quaternion_rotation"]


@njit(cache=True, error_model="numpy", inline="always")
def _t(a):
    return (a[0], a[1], a[2])


@njit(cache=True, error_model="numpy", inline="always")
def _store(out, a):
    out[0], out[1], out[2] = a[0], a[1], a[2]


@njit(cache=True, error_model="numpy", inline="always")
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, error_model="numpy", inline="always")
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, error_model="numpy", inline="always")
def _scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@njit(cache=True, error_model="numpy", inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, error_model="numpy", inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, error_model="numpy", inline="always")
def _mv(A, v):
    return (
        A[0, 0] * v[0] + A[0, 1] * v[1] + A[0, 2] * v[2],
        A[1, 0] * v[0] + A[1, 1] * v[1] + A[1, 2] * v[2],
        A[2, 0] * v[0] + A[2, 1] * v[1] + A[2, 2] * v[2],
    )


@njit(cache=True, error_model="numpy", inline="always")
def _mtv(A, v):
    """Aᵀ v (the transpose is a view)."""
    return _mv(A.T, v)


@njit(cache=True, error_model="numpy", inline="always")
def _mm(A, B, out):
    """out = A B."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, error_model="numpy", inline="always")
def _translation(X):
    return (X[0, 3], X[1, 3], X[2, 3])


@njit(cache=True, error_model="numpy")
def _solve(A, B):
    """X with A X = B, Gaussian elimination with partial pivoting (A (n, n), B (n, m)); A, B kept."""
    n, m = B.shape
    a = A.copy()
    x = B.copy()
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            for j in range(m):
                x[k, j], x[p, j] = x[p, j], x[k, j]
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            for j in range(k, n):
                a[i, j] -= f * a[k, j]
            for j in range(m):
                x[i, j] -= f * x[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            s = x[k, j]
            for i in range(k + 1, n):
                s -= a[k, i] * x[i, j]
            x[k, j] = s / a[k, k]
    return x


@njit(cache=True, error_model="numpy")
def _smallest_singular_value(K):
    """σ_min of a 3×3 matrix: √ of the smallest eigenvalue of K Kᵀ, in closed form."""
    S = K @ K.T
    p1 = S[0, 1] ** 2 + S[0, 2] ** 2 + S[1, 2] ** 2
    q = (S[0, 0] + S[1, 1] + S[2, 2]) / 3.0
    p2 = (S[0, 0] - q) ** 2 + (S[1, 1] - q) ** 2 + (S[2, 2] - q) ** 2 + 2.0 * p1
    if p2 <= 0.0:
        return np.sqrt(max(q, 0.0))
    p = np.sqrt(p2 / 6.0)
    B = (S - q * np.eye(3)) / p
    det = (
        B[0, 0] * (B[1, 1] * B[2, 2] - B[1, 2] * B[2, 1])
        - B[0, 1] * (B[1, 0] * B[2, 2] - B[1, 2] * B[2, 0])
        + B[0, 2] * (B[1, 0] * B[2, 1] - B[1, 1] * B[2, 0])
    )
    phi = np.arccos(min(max(det / 2.0, -1.0), 1.0)) / 3.0
    return np.sqrt(max(q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0), 0.0))


@njit(cache=True, error_model="numpy")
def quaternion_rotation(q, out):
    """out = R_WO of a (w, x, y, z) quaternion, normalised first.

    The float twin of :func:`cybhand_drake.hand.quaternion_to_rotation`, which the Drake path uses.
    """
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    out[0, 0], out[0, 1], out[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    out[1, 0], out[1, 1], out[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    out[2, 0], out[2, 1], out[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@njit(cache=True, error_model="numpy")
def _rpy_quaternion(rpy):
    """(w, x, y, z) of R = R_z(yaw) R_y(pitch) R_x(roll), as Drake's ``RollPitchYaw.ToQuaternion``."""
    cr, sr = np.cos(0.5 * rpy[0]), np.sin(0.5 * rpy[0])
    cp, sp = np.cos(0.5 * rpy[1]), np.sin(0.5 * rpy[1])
    cy, sy = np.cos(0.5 * rpy[2]), np.sin(0.5 * rpy[2])
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@njit(cache=True, error_model="numpy", inline="always")
def _quaternion_error(desired, actual):
    """e_R (3,) of (w, x, y, z) tuples: the float twin of :func:`cybhand_drake.grasp_math.quaternion_error`."""
    wd, xd, yd, zd = desired
    wa, xa, ya, za = actual
    s = 2.0 if wd * wa + (xd * xa + yd * ya + zd * za) >= 0.0 else -2.0
    return np.array(
        [
            s * (wa * xd - wd * xa - (yd * za - zd * ya)),
            s * (wa * yd - wd * ya - (zd * xa - xd * za)),
            s * (wa * zd - wd * za - (xd * ya - yd * xa)),
        ]
    )


@njit(cache=True, error_model="numpy", inline="always")
def _quaternion_product(a, b):
    """a ⊗ b of (w, x, y, z) quaternions: the float twin of :func:`cybhand_drake.grasp_math.quaternion_product`."""
    return np.array(
        [
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ]
    )


@njit(cache=True, error_model="numpy", inline="always")
def _small_rotation(theta):
    """normalise(1, θ/2): the float twin of :func:`cybhand_drake.grasp_math.small_rotation_quaternion`."""
    q = np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
    return q / np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
