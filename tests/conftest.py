"""Shared fixtures: the default closed loop and a model-plant context at its grasp."""

import numpy as np
import pytest

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop


@pytest.fixture(scope="session")
def loop():
    """The paper's scenario, built once."""
    return build_closed_loop(ScenarioConfig())


@pytest.fixture
def moving_state(loop):
    """A grasp state with the object moving (twist u̇) and the fingers following it.

    Returns (x, u_dot): plant state (nq + nv,) and the object twist (v_WO, ω_WO).
    """
    from cybhand_drake.systems.mapper import analytic_joint_motion

    hand = loop.hand
    context = hand.plant.CreateDefaultContext()
    x = loop.initial_state()
    u_dot = np.array([0.01, -0.02, 0.015, 0.3, -0.2, 0.25])
    x[hand.nq + hand.object_linear_v] = u_dot[:3]
    x[hand.nq + hand.object_angular_v] = u_dot[3:]
    hand.plant.SetPositionsAndVelocities(context, x)
    N, _ = analytic_joint_motion(hand, context, x)
    x[hand.nq + hand.hand_v] = N @ u_dot
    return x, u_dot
