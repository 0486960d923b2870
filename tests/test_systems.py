"""The LeafSystems: trajectory source outputs, AutoDiffXd conversion of the whole loop."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RollPitchYaw
from pydrake.trajectories import PiecewisePolynomial

from cybhand_drake.config import TrajectoryConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.analysis.linearize import closed_loop_step, discrete_state
from cybhand_drake.systems.trajectory import (
    PORTS,
    ObjectTrajectorySource,
    SinusoidReference,
    TrajectoryReference,
    desired_twist,
    sinusoid_source,
    trajectory_source,
)


def _angular_velocity_by_differences(reference, t, h=1e-6):
    """ω from R(t+h) R(t−h)ᵀ ≈ exp(2h [ω]×), an oracle independent of the RPY rate formula."""
    R = [RollPitchYaw(reference(t + s)[0][3:]).ToRotationMatrix().matrix() for s in (h, -h)]
    W = (R[0] @ R[1].T - R[1] @ R[0].T) / (4 * h)  # skew part ≈ [ω]×
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def _outputs(source, t):
    context = source.CreateDefaultContext()
    context.SetTime(t)
    return [source.GetOutputPort(name).Eval(context) for name in PORTS]


def test_sinusoid_in_cpp_equals_the_python_source_and_its_derivatives():
    rest = np.array([0.0, 0.0, 0.085, 0.1, -0.2, 0.3])
    config = TrajectoryConfig(amplitude=(0.01, 0.02, 0.005, 0.1, 0.05, -0.08), period=2.0, phase=0.4)
    reference = SinusoidReference.from_config(config, rest)
    cpp, python = sinusoid_source(reference), ObjectTrajectorySource(reference)
    assert isinstance(trajectory_source(reference), type(cpp)) and isinstance(trajectory_source(lambda t: reference(t)), type(python))
    t, h = 0.37, 1e-5
    pose, rate, accel = _outputs(cpp, t)
    for a, b in zip(_outputs(cpp, t), _outputs(python, t)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    w = 2 * np.pi / 2.0
    np.testing.assert_allclose(pose, rest + np.array(config.amplitude) * np.sin(w * t + 0.4), atol=1e-15)
    np.testing.assert_allclose(rate, (reference(t + h)[0] - reference(t - h)[0]) / (2 * h), atol=1e-9)
    np.testing.assert_allclose(accel, (reference(t + h)[1] - reference(t - h)[1]) / (2 * h), atol=1e-7)
    twist, _ = desired_twist(pose, rate, accel)
    np.testing.assert_allclose(twist[3:], _angular_velocity_by_differences(reference, t), atol=1e-8)
    # Both convert to AutoDiffXd with the loop.
    cpp_ad = cpp.ToAutoDiffXd()
    context = cpp_ad.CreateDefaultContext()
    context.SetTime(t)
    np.testing.assert_allclose([v.value() for v in cpp_ad.GetOutputPort(PORTS[1]).Eval(context)], rate, atol=0)


def test_any_drake_trajectory_drives_the_source():
    times = np.linspace(0.0, 2.0, 9)
    knots = np.vstack([0.01 * np.sin(times), 0.02 * times, 0.085 + 0 * times, 0.1 * times, 0 * times, -0.05 * times])
    trajectory = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(times, knots)
    reference = TrajectoryReference(trajectory)
    t = 0.83
    pose, rate, _ = _outputs(ObjectTrajectorySource(reference), t)
    np.testing.assert_allclose(pose, trajectory.value(t)[:, 0], atol=1e-15)
    np.testing.assert_allclose(rate, trajectory.EvalDerivative(t, 1)[:, 0], atol=1e-15)
    np.testing.assert_allclose(desired_twist(pose, rate, rate)[0][3:], _angular_velocity_by_differences(reference, t), atol=1e-8)
    with pytest.raises(ConfigError, match="6×1"):
        TrajectoryReference(PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.ones((3, 2))))


def test_whole_loop_converts_to_autodiff_with_exact_step_derivatives(loop):
    """The AutoDiffXd one-step map equals the float step and its finite differences.

    The step includes the controller's integral update (it reads the plant's contact
    torques), so this also exercises the force measurement under AutoDiffXd.
    """
    float_context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(float_context)
    float_context.SetTime(0.2)
    x0 = discrete_state(float_context)
    diagram_ad = loop.diagram.ToAutoDiffXd()
    context_ad = diagram_ad.CreateDefaultContext()
    context_ad.SetTime(0.2)
    x1 = closed_loop_step(diagram_ad, context_ad, InitializeAutoDiff(x0)[:, 0])
    np.testing.assert_allclose(ExtractValue(x1)[:, 0], closed_loop_step(loop.diagram, float_context, x0), atol=1e-14)
    A = ExtractGradient(x1)
    assert A.shape == (len(x0), len(x0))
    hand = loop.hand
    n_plant = hand.nq + hand.nv
    assert np.abs(A[n_plant:, :n_plant]).max() > 1.0, "the integrals must depend on the plant state"
    # Columns for a finger joint angle, the object's height and a controller integral.
    for column, h in [(hand.hand_q[4], 1e-7), (hand.object_position_q[2], 1e-8), (len(x0) - 10, 1e-5)]:
        up, down = x0.copy(), x0.copy()
        up[column] += h
        down[column] -= h
        fd = (closed_loop_step(loop.diagram, float_context, up) - closed_loop_step(loop.diagram, float_context, down)) / (2 * h)
        np.testing.assert_allclose(A[:, column], fd, rtol=1e-4, atol=1e-5 * max(1.0, np.abs(fd).max()))
