"""Grasp analysis against finite differences of forward kinematics, statics and closed forms."""

import numpy as np
import pytest

from cybhand_drake.analysis.grasp_quality import analyse_grasp, force_closure, friction_margins, trajectory_singularity
from cybhand_drake.grasp_math import grasp_map


@pytest.fixture
def grasp_state(loop):
    hand = loop.hand
    context = hand.plant.CreateDefaultContext()
    x = loop.initial_state()
    return hand, context, x, analyse_grasp(hand, context, x, squeeze_force=loop.config.grasp.squeeze_force)


def test_singular_values_match_finite_differences_of_the_contact_points(grasp_state):
    hand, context, x, quality = grasp_state
    plant = hand.plant
    plant.SetPositionsAndVelocities(context, x)
    p_TipC = hand.contacts(context, x).p_TipC
    h = 1e-7
    for i, (frame, cols) in enumerate(zip(hand.tip_frames, hand.finger_v)):
        J = np.zeros((3, 3))
        for k, col in enumerate(cols):
            points = []
            for sign in (1, -1):
                q = x[: hand.nq].copy()
                q[hand.hand_q[col]] += sign * h
                plant.SetPositions(context, q)
                points.append(plant.CalcPointsPositions(context, frame, p_TipC[i], hand.world_frame)[:, 0])
            J[:, k] = (points[0] - points[1]) / (2 * h)
        sigma = np.linalg.svd(J, compute_uv=False)
        np.testing.assert_allclose(quality.sigma[i], sigma, rtol=1e-6)
        assert quality.manipulability[i] == pytest.approx(abs(np.linalg.det(J)), rel=1e-6)
    assert quality.condition_number == pytest.approx(quality.sigma.max() / quality.sigma.min(), rel=1e-12)
    assert quality.distance_to_singularity == pytest.approx(quality.sigma[:, 2].min(), rel=1e-12)


def test_holding_forces_balance_the_weight_inside_the_cones(grasp_state, loop):
    hand, context, x, quality = grasp_state
    contacts = hand.contacts(context, x)
    wrench = grasp_map(contacts.r) @ quality.forces.reshape(-1)
    np.testing.assert_allclose(wrench, np.r_[-hand.object_mass * hand.gravity, np.zeros(3)], atol=1e-12)
    assert np.all(quality.friction_ratio < 1) and np.all(quality.friction_margin_deg > 0)
    assert quality.force_closure and quality.closure_margin > 0 and quality.epsilon > 0


def test_friction_margins_closed_form():
    n = np.array([[0.0, 0.0, 1.0]] * 4)  # outward normals: the fingers push along −z
    mu = 0.5
    boundary = np.array([mu, 0.0, -1.0])  # exactly on the cone
    inside = np.array([0.0, 0.0, -2.0])
    forces = np.array([boundary, inside, 2 * boundary, np.array([1.0, 0.0, -1.0])])
    ratio, margin = friction_margins(forces, n, mu)
    np.testing.assert_allclose(ratio, [1.0, 0.0, 1.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(margin, np.degrees(np.arctan(mu) - np.array([np.arctan(mu), 0, np.arctan(mu), np.pi / 4])), atol=1e-9)


def test_force_closure_needs_friction_and_surrounding_contacts():
    # Four contacts on the equator of a unit-radius sphere, normals outward.
    angles = np.arange(4) * np.pi / 2
    r = np.c_[np.cos(angles), np.sin(angles), np.zeros(4)] * 0.03
    normals = r / 0.03
    assert force_closure(r, normals, 0.5)[0]
    # Frictionless point contacts: four cannot resist every wrench in 3-D (at least seven are needed).
    assert not force_closure(r, normals, 0.0)[0]
    # All four fingers on one side cannot pull the object towards them.
    r_side = np.c_[np.full(4, 0.03), np.zeros(4), np.zeros(4)] + np.c_[np.zeros(4), [-1e-3, 1e-3, 0, 0], [0, 0, -1e-3, 1e-3]]
    assert not force_closure(r_side, np.tile([1.0, 0.0, 0.0], (4, 1)), 0.5)[0]


def test_distance_to_singularity_along_the_trajectory(loop, grasp_state):
    _, _, _, quality = grasp_state
    track = trajectory_singularity(loop, duration=loop.config.trajectory.period, samples=21)
    assert track.distance[0] == pytest.approx(quality.distance_to_singularity, rel=1e-6)
    assert track.distance.min() == pytest.approx(track.distance[np.argmin(track.distance)])
    assert 0 < track.distance.min() <= track.distance[0] and track.closest_finger in range(4)
    np.testing.assert_allclose(track.condition_number, track.sigma.max(axis=(1, 2)) / track.distance, rtol=1e-12)


def test_a_runs_smallest_finger_singular_value_is_numpys_svd_of_drakes_contact_jacobians(loop):
    """min_finger_sigma_m_per_rad and the logs' σ columns against Drake's Jacobians at the contacts, rebuilt from the logged state."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from cybhand_drake.simulation import simulate

    result = simulate(loop, duration=0.6)
    logs, hand = result.logs, loop.hand
    plant, world = hand.plant, hand.world_frame
    context = plant.CreateDefaultContext()
    radius = hand.geometry.object_half_size[0]  # the scenario's object is a sphere
    columns = [f"sigma_min_finger_{i} [m/rad]" for i in range(1, 5)]
    for k in np.linspace(0, len(logs) - 1, 7).astype(int):
        row = logs.iloc[k]
        q = np.zeros(hand.nq)
        q[hand.hand_q] = [row[f"q_{name} [rad]"] for name in hand.joint_names]
        q[hand.object_quaternion_q] = [row[f"quat_WO_{axis} [-]"] for axis in "wxyz"]
        q[hand.object_position_q] = p_WO = np.array([row[f"p_WO_{axis} [m]"] for axis in "xyz"])
        plant.SetPositions(context, q)
        for i, (frame, cols) in enumerate(zip(hand.tip_frames, hand.finger_v)):
            p_WS = plant.CalcPointsPositions(context, frame, hand.geometry.p_TipS[i], world)[:, 0]
            p_WC = p_WO + radius * (p_WS - p_WO) / np.linalg.norm(p_WS - p_WO)  # the sphere's point nearest the fingertip's
            p_TipC = plant.CalcPointsPositions(context, world, p_WC, frame)[:, 0]
            J = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, frame, p_TipC, world, world)[:, cols]
            assert row[columns[i]] == pytest.approx(np.linalg.svd(J, compute_uv=False)[-1], rel=1e-9)
    assert result.metrics["min_finger_sigma_m_per_rad"] == logs[columns].to_numpy().min()
    assert result.metrics["min_finger_sigma_m_per_rad"] == pytest.approx(0.0306, abs=1e-4)  # 32.7 mm/rad at the grasp (measured)
