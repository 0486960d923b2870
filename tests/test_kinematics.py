"""Hand kinematics, the analytic mapper and Eq. 11 against Drake's own computations."""

import numpy as np
import pytest
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from cybhand_drake.grasp_math import grasp_map
from cybhand_drake.systems.mapper import analytic_joint_motion


def _context(loop, x):
    plant = loop.hand.plant
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x)
    return context


def test_initial_grasp_touches_the_object_with_the_commanded_penetration(loop):
    hand = loop.hand
    x = loop.initial_state()
    contacts = hand.contacts(_context(loop, x), x)
    depth = hand.geometry.tip_radius - np.linalg.norm(contacts.p_WS - contacts.p_WC, axis=1)
    # The balanced squeeze's, m g / (4 sin 20°) = 0.358 N a finger, at the pair's stiffness in series.
    squeeze = loop.controller.balance * hand.object_mass
    assert squeeze == pytest.approx(hand.object_mass * 9.81 / (4 * np.sin(0.35)), rel=1e-6)
    np.testing.assert_allclose(depth, squeeze / hand.geometry.stiffness, rtol=1e-6)
    # Contact normals point from the object towards each fingertip centre.
    towards = (contacts.p_WS - contacts.p_WC) / np.linalg.norm(contacts.p_WS - contacts.p_WC, axis=1)[:, None]
    np.testing.assert_allclose(contacts.n_W, towards, atol=1e-9)


def test_finger_jacobians_match_finite_differences(moving_state, loop):
    hand = loop.hand
    plant = hand.plant
    x, _ = moving_state
    context = _context(loop, x)
    contacts = hand.contacts(context, x)
    blocks = hand.finger_jacobians(context, contacts.p_TipC)
    h = 1e-7
    for i, (frame, cols) in enumerate(zip(hand.tip_frames, hand.finger_v)):
        for j, col in enumerate(cols):
            points = []
            for sign in (1, -1):
                q = x[: hand.nq].copy()
                q[hand.hand_q[col]] += sign * h
                plant.SetPositions(context, q)
                points.append(plant.CalcPointsPositions(context, frame, contacts.p_TipC[i], plant.world_frame())[:, 0])
            np.testing.assert_allclose(blocks[i][:, j], (points[0] - points[1]) / (2 * h), atol=1e-8)


def test_grasp_map_transpose_carries_the_fingertips_with_the_object(moving_state, loop):
    """With Θ̇ = N u̇, each fingertip's material point at the contact moves with the object's."""
    hand = loop.hand
    plant = hand.plant
    x, u_dot = moving_state
    context = _context(loop, x)
    contacts = hand.contacts(context, x)
    object_points = grasp_map(contacts.r).T @ u_dot
    for i, frame in enumerate(hand.tip_frames):
        V = frame.body().EvalSpatialVelocityInWorld(context)
        p_TipC_W = plant.EvalBodyPoseInWorld(context, frame.body()).rotation() @ contacts.p_TipC[i]
        v_tip = V.Shift(p_TipC_W).translational()
        np.testing.assert_allclose(v_tip, object_points[3 * i : 3 * i + 3], atol=1e-12)


def test_mapper_bias_keeps_contact_accelerations_matched(moving_state, loop):
    """κ (N ü + b) + κ̇Θ̇ equals the acceleration of the object's material points (Drake)."""
    hand = loop.hand
    plant = hand.plant
    x, _ = moving_state
    context = _context(loop, x)
    N, b = analytic_joint_motion(hand, context, x)
    u_ddot = np.array([0.2, -0.1, 0.3, 2.0, -1.0, 1.5])
    v_dot = np.zeros(hand.nv)
    v_dot[hand.hand_v] = N @ u_ddot + b
    v_dot[hand.object_linear_v] = u_ddot[:3]
    v_dot[hand.object_angular_v] = u_ddot[3:]
    contacts = hand.contacts(context, x)
    X_WO = plant.EvalBodyPoseInWorld(context, hand.object_body)
    def point_acceleration(frame, p):
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, frame, p, plant.world_frame(), plant.world_frame()
        )
        bias = plant.CalcBiasTranslationalAcceleration(
            context, JacobianWrtVariable.kV, frame, p, plant.world_frame(), plant.world_frame()
        )[:, 0]
        return J @ v_dot + bias

    for i, frame in enumerate(hand.tip_frames):
        tip = point_acceleration(frame, contacts.p_TipC[i])
        p_OC = X_WO.inverse().multiply(contacts.p_WC[i])
        obj = point_acceleration(hand.object_body.body_frame(), p_OC)
        np.testing.assert_allclose(tip, obj, atol=1e-10)


def test_dls_mapper_equals_exact_away_from_singularities(moving_state, loop):
    hand = loop.hand
    x, _ = moving_state
    context = _context(loop, x)
    exact = analytic_joint_motion(hand, context, x)
    damped = analytic_joint_motion(hand, context, x, damping=(0.01, 0.005))
    np.testing.assert_allclose(damped[0], exact[0], atol=1e-12)
    # Forced damping (threshold above every σ) changes N, but bounds it.
    heavy = analytic_joint_motion(hand, context, x, damping=(1.0, 0.05))
    assert not np.allclose(heavy[0], exact[0], atol=1e-3)
    assert np.linalg.norm(heavy[0], 2) < np.linalg.norm(exact[0], 2)


def test_computed_torque_matches_inverse_dynamics(moving_state, loop):
    """τ of Eq. 11 is Drake's inverse dynamics of Θ̈ with the fingertip forces −φ applied."""
    hand = loop.hand
    plant = hand.plant
    x, _ = moving_state
    diagram_context = loop.diagram.CreateDefaultContext()
    loop.plant.SetPositionsAndVelocities(loop.plant.GetMyMutableContextFromRoot(diagram_context), x)
    controller_context = loop.controller.GetMyContextFromRoot(diagram_context)
    terms = loop.controller.terms(controller_context)

    context = _context(loop, x)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)  # gravity and joint damping
    contacts = hand.contacts(context, x)
    for i, body in enumerate(hand.tip_bodies):
        X_WTip = plant.EvalBodyPoseInWorld(context, body)
        on_finger = -terms.fingertip_force[3 * i : 3 * i + 3]
        # Spatial force on the tip body about its origin, from −φ_i at the contact point.
        r = X_WTip.rotation() @ contacts.p_TipC[i]
        body.AddInForce(context, np.zeros(3), SpatialForce(np.cross(r, on_finger), on_finger), plant.world_frame(), forces)
    v_dot = np.zeros(hand.nv)
    v_dot[hand.hand_v] = terms.joint_acceleration
    tau_id = plant.CalcInverseDynamics(context, v_dot, forces)[hand.hand_v]
    np.testing.assert_allclose(terms.torque, tau_id, atol=1e-12, rtol=1e-9)
    assert np.max(np.abs(tau_id)) > 0.01  # the check is not between two zero vectors (0.026 N m here)


def test_commanded_wrench_is_applied_through_the_grasp_map(loop):
    """G φ equals F_b: the internal force and its integral add no net wrench."""
    diagram_context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(diagram_context)
    terms = loop.controller.terms(loop.controller.GetMyContextFromRoot(diagram_context))
    np.testing.assert_allclose(terms.grasp_map @ terms.fingertip_force, terms.object_wrench, atol=1e-12)
    # At rest the linear part is Newton's law for the commanded acceleration, against gravity.
    expected = loop.hand.object_mass * (terms.object_acceleration[:3] + np.array([0.0, 0.0, 9.81]))
    np.testing.assert_allclose(terms.object_wrench[:3], expected, rtol=1e-9)
