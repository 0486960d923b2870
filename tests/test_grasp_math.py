"""The grasp mathematics against closed forms, Drake and finite differences."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix

from cybhand_drake.grasp_math import (
    cross,
    dls_damping,
    grasp_map,
    internal_force,
    null_space_projector,
    quaternion_error,
    right_pseudoinverse,
    skew,
    solve,
)
from cybhand_drake.kernels import rpy_to_angular

RNG = np.random.default_rng(7)
#: Contact lever arms of a generic (asymmetric) four-finger grasp [m].
R_CONTACTS = RNG.normal(scale=0.03, size=(4, 3))


def test_skew_and_cross_are_the_cross_product():
    a, b = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), atol=1e-15)
    stacked = skew(R_CONTACTS)
    assert stacked.shape == (4, 3, 3)
    np.testing.assert_allclose(stacked[2], skew(R_CONTACTS[2]), atol=0)


def test_grasp_map_gives_net_wrench():
    phi = RNG.normal(size=12)
    forces = phi.reshape(4, 3)
    expected = np.r_[forces.sum(axis=0), sum(np.cross(r, f) for r, f in zip(R_CONTACTS, forces))]
    np.testing.assert_allclose(grasp_map(R_CONTACTS) @ phi, expected, atol=1e-14)


def test_grasp_map_transpose_gives_material_point_velocities():
    twist = RNG.normal(size=6)
    expected = np.concatenate([twist[:3] + np.cross(twist[3:], r) for r in R_CONTACTS])
    np.testing.assert_allclose(grasp_map(R_CONTACTS).T @ twist, expected, atol=1e-14)


def test_null_space_forces_exert_no_wrench():
    G = grasp_map(R_CONTACTS)
    P = null_space_projector(G)
    np.testing.assert_allclose(G @ P, 0, atol=1e-14)
    np.testing.assert_allclose(P @ P, P, atol=1e-13)
    np.testing.assert_allclose(P, P.T, atol=1e-14)
    assert np.linalg.matrix_rank(P, tol=1e-9) == 6
    normals = R_CONTACTS / np.linalg.norm(R_CONTACTS, axis=1)[:, None]
    phi_cd = internal_force(normals, 2.0, P)
    np.testing.assert_allclose(G @ phi_cd, 0, atol=1e-13)
    np.testing.assert_allclose(G @ right_pseudoinverse(G), np.eye(6), atol=1e-12)


def test_generic_solve_matches_lapack_and_differentiates():
    a0 = RNG.normal(size=(4, 4)) + 4 * np.eye(4)
    b = RNG.normal(size=4)
    # Differentiate x(a) = a⁻¹ b along the direction of a's first entry.
    a_ad = np.array(a0, dtype=object)
    a_ad[0, 0] = AutoDiffXd(a0[0, 0], np.array([1.0]))
    for i in range(4):
        for j in range(4):
            if (i, j) != (0, 0):
                a_ad[i, j] = AutoDiffXd(a0[i, j], np.array([0.0]))
    x = solve(a_ad, b)
    np.testing.assert_allclose(ExtractValue(x)[:, 0], np.linalg.solve(a0, b), rtol=1e-12)
    h = 1e-6
    a1 = a0.copy()
    a1[0, 0] += h
    fd = (np.linalg.solve(a1, b) - np.linalg.solve(a0 - np.diag([h, 0, 0, 0]), b)) / (2 * h)
    np.testing.assert_allclose(ExtractGradient(x)[:, 0], fd, rtol=1e-6, atol=1e-9)
    stacked = RNG.normal(size=(3, 3, 3)) + 3 * np.eye(3)
    rhs = RNG.normal(size=(3, 3, 2))
    np.testing.assert_allclose(solve(stacked, rhs), np.linalg.solve(stacked, rhs), rtol=1e-12)


def test_float_solve_is_numpy_bit_for_bit_and_raises_on_singular_systems():
    a = RNG.normal(size=(4, 3, 3)) + 3 * np.eye(3)
    b = RNG.normal(size=(4, 3, 7))
    np.testing.assert_array_equal(solve(a, b), np.linalg.solve(a, b))
    g = grasp_map(R_CONTACTS)
    np.testing.assert_array_equal(solve(g @ g.T, g), np.linalg.solve(g @ g.T, g))
    with pytest.warns(RuntimeWarning), pytest.raises(np.linalg.LinAlgError):
        solve(np.zeros((3, 3)), np.ones((3, 2)))


def test_quaternion_error_is_the_rotation_vector_to_second_order():
    R_a = RotationMatrix(RollPitchYaw(0.2, -0.1, 0.4))
    for angle in (1e-3, 1e-2):
        axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
        R_d = RotationMatrix(AngleAxis(angle, axis)) @ R_a
        e = quaternion_error(R_d.ToQuaternion().wxyz(), R_a.ToQuaternion().wxyz())
        np.testing.assert_allclose(e, angle * axis, atol=angle**3)
    # q and -q are the same attitude: the error must not flip.
    q = R_a.ToQuaternion().wxyz()
    np.testing.assert_allclose(quaternion_error(-q, q), 0, atol=1e-15)


def test_dls_damping_rule():
    assert dls_damping(0.02, 0.01, 0.005) == 0.0
    assert dls_damping(0.01, 0.01, 0.005) == 0.0
    assert dls_damping(0.0, 0.01, 0.005) == pytest.approx(0.005, rel=1e-12)
    assert dls_damping(0.005, 0.01, 0.005) == pytest.approx(0.005 * np.sqrt(0.75), rel=1e-12)


def test_rpy_to_angular_matches_drake_and_finite_differences():
    rpy, rate, accel = np.array([0.3, -0.4, 0.7]), np.array([0.5, -0.2, 0.9]), np.array([-1.0, 0.6, 0.3])
    omega, alpha = rpy_to_angular(rpy, rate, accel)
    np.testing.assert_allclose(omega, RollPitchYaw(rpy).CalcAngularVelocityInParentFromRpyDt(rate), atol=1e-14)
    h = 1e-6

    def omega_at(t):
        return rpy_to_angular(rpy + rate * t + 0.5 * accel * t * t, rate + accel * t, accel)[0]

    np.testing.assert_allclose(alpha, (omega_at(h) - omega_at(-h)) / (2 * h), atol=1e-8)
    # The same text on AutoDiffXd object arrays (the controller's linearisation path).
    ad = [np.array([AutoDiffXd(v) for v in a], dtype=object) for a in (rpy, rate, accel)]
    omega_ad, alpha_ad = rpy_to_angular.py_func(*ad)
    np.testing.assert_allclose([w.value() for w in omega_ad], omega, atol=1e-15)
    np.testing.assert_allclose([a.value() for a in alpha_ad], alpha, atol=1e-15)


def test_the_hold_force_pushes_a_contact_back_along_the_surface_by_its_tangential_displacement():
    """A contact 1 mm along the surface from its place (and 0.2 mm into the normal): −k times the tangential 1 mm, in W."""
    from pydrake.math import RollPitchYaw

    from cybhand_drake.grasp_math import hold_force

    R = RollPitchYaw(0.3, -0.2, 0.9).ToRotationMatrix().matrix()
    n_O = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    t_O = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    held = 0.015 * n_O
    r_W = (held + 1e-3 * t_O + 2e-4 * n_O) @ R.T
    force = hold_force(r_W, n_O @ R.T, R, held, 2000.0)
    np.testing.assert_allclose(force, -2000.0 * 1e-3 * t_O @ R.T, atol=1e-12)
    assert np.allclose(hold_force(held @ R.T, n_O @ R.T, R, held, 2000.0), 0.0)
