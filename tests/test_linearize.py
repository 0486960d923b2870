"""The linearised closed loop against finite differences, the nonlinear simulation and control theory."""

import json

import numpy as np
import pytest

from cybhand_drake.analysis.figures import plot_linear_check, plot_step_response
from cybhand_drake.cli import EXIT_USAGE, main
from cybhand_drake.config import CONTROLLERS, ScenarioConfig, SimulationConfig, TrajectoryConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.errors import ConfigError
from cybhand_drake.analysis.linearize import (
    LinearizationWarning,
    build_linearization_loop,
    closed_loop_step,
    find_operating_point,
    grasp_perturbation,
    linearize,
    nonlinear_response,
    state_to_tangent,
    tangent_to_state,
)
from cybhand_drake.simulation import simulate
from cybhand_drake.analysis.stability import actuator_margins, analyse_stability, gain_sweep, pose_response, with_gains

STEPS = 200  # 0.2 s at the default 1 ms step


@pytest.fixture(scope="module")
def linear():
    """(loop, operating point, model) of the default analytic scenario."""
    loop = build_linearization_loop(ScenarioConfig())
    op = find_operating_point(loop)
    return loop, op, linearize(loop, operating_point=op)


def _step_function(loop, op, offset=None):
    """ξ ↦ ξ_next of the float loop, in tangent coordinates about x*."""
    diagram = loop.diagram
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("joint_torque_disturbance").FixValue(context, np.zeros(12))
    diagram.GetInputPort("object_pose_offset").FixValue(context, np.zeros(6) if offset is None else offset)
    context.SetTime(op.t)
    return lambda xi: state_to_tangent(loop, op.x, closed_loop_step(diagram, context, tangent_to_state(loop, op.x, xi)))


def test_tangent_coordinates_invert_and_ignore_the_quaternion_norm(linear):
    loop, op, _ = linear
    xi = np.random.default_rng(0).normal(scale=1e-3, size=54)
    np.testing.assert_allclose(state_to_tangent(loop, op.x, tangent_to_state(loop, op.x, xi)), xi, atol=1e-15)
    x = op.x.copy()
    x[loop.hand.object_quaternion_q] *= 1.3
    np.testing.assert_allclose(state_to_tangent(loop, op.x, x), np.zeros(54), atol=1e-15)


def test_exact_derivatives_match_finite_differences(linear):
    loop, op, model = linear
    assert model.A.shape == (54, 54) and model.B.shape == (54, 6) and model.C.shape == (6, 54)
    step = _step_function(loop, op)
    for column, h in [(1, 1e-7), (13, 1e-7), (16, 1e-8), (20, 1e-6), (40, 1e-6), (50, 1e-5)]:
        e = np.zeros(54)
        e[column] = h
        fd = (step(e) - step(-e)) / (2 * h)
        np.testing.assert_allclose(model.A[:, column], fd, rtol=0, atol=1e-5 * np.abs(fd).max())
    for column, h in [(1, 1e-7), (5, 1e-6)]:
        e = np.zeros(6)
        e[column] = h
        fd = (_step_function(loop, op, e)(np.zeros(54)) - _step_function(loop, op, -e)(np.zeros(54))) / (2 * h)
        np.testing.assert_allclose(model.B[:, column], fd, rtol=0, atol=1e-5 * np.abs(fd).max())


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_linear_prediction_matches_the_nonlinear_loop(controller):
    """A 0.1 mm, 0.5 mrad displacement of the held grasp evolves as A^k predicts, within 5 %."""
    if controller == "neural":
        pytest.importorskip("cybhand_drake.systems.neural")
    try:
        loop = build_linearization_loop(ScenarioConfig(controller=controller))
    except ConfigError as err:
        if "checkpoint" not in str(err):
            raise
        pytest.skip(f"no trained network: {err}")
    op = find_operating_point(loop)
    model = linearize(loop, operating_point=op)
    assert model.wall_time_s < 5.0
    dp = 1e-4 * np.array([0.6, -0.5, 0.62]) / np.linalg.norm([0.6, -0.5, 0.62])  # 0.1 mm [m]
    dtheta = 5e-4 * np.array([0.3, 0.25, -0.33]) / np.linalg.norm([0.3, 0.25, -0.33])  # 0.5 mrad [rad]
    xi0 = grasp_perturbation(loop, op.x, dp, dtheta)
    nonlinear = nonlinear_response(loop, op, xi0, STEPS) @ model.C.T
    predicted = model.predict(xi0, STEPS)
    # The perturbation must actually be corrected over the window, not merely sit still.
    assert np.abs(nonlinear[-1, :3]).max() < 0.5 * np.abs(dp).max()
    assert np.abs(nonlinear[:, :3] - predicted[:, :3]).max() <= 0.05 * np.linalg.norm(dp)
    assert np.abs(nonlinear[:, 3:] - predicted[:, 3:]).max() <= 0.05 * np.linalg.norm(dtheta)


def test_default_gains_are_stable_and_the_unstable_ones_drop_the_object(linear):
    loop, op, model = linear
    report = analyse_stability(model)
    assert report.stable and report.spectral_radius_regulated < 0.999
    # The slowest regulated mode is the PID's integral pole, s ≈ −Ki/Kp (Kd Kp ≫ Ki).
    assert abs(report.dominant_modes[0].rate - (-2.0)) < 0.15
    config = ScenarioConfig()
    sweep = gain_sweep(config, [1e2, 1e4], [10.0, 200.0, 3000.0], operating_point=op)
    unstable = set(sweep.unstable_gains())
    # Continuous Routh (Kd Kp > Ki) fails at (1e2, 10); the 1 ms step fails at Kd dt > 2.
    assert {(1e2, 10.0), (1e4, 3000.0), (1e2, 3000.0)} <= unstable and (1e4, 200.0) not in unstable
    still = ScenarioConfig(trajectory=TrajectoryConfig(amplitude=(0.0,) * 6), simulation=SimulationConfig(settle_s=0.2))
    for kp, kd in [(1e2, 10.0), (1e4, 3000.0)]:
        result = simulate(build_closed_loop(with_gains(still, kp, kd)), duration=1.5)
        assert result.status != "ok", (kp, kd, result.metrics)
    assert simulate(build_closed_loop(still), duration=0.3).status == "ok"


def test_pose_response_has_unit_dc_gain_and_the_actuators_have_margin(linear):
    loop, op, model = linear
    response = pose_response(model)
    for axis, figures in response.items():
        assert abs(figures["dc_gain"] - 1.0) < 1e-6, axis  # integral action: no steady-state error
        assert 1.0 < figures["bandwidth_hz"] < 100.0 and figures["overshoot_percent"] < 20.0
    torque = linearize(loop, operating_point=op, input="joint_torque_disturbance", output="joint_torque")
    margins = actuator_margins(torque)
    assert len(margins) == 12 and all(0.5 < m["modulus_margin"] <= 1.0 + 1e-9 for m in margins)


def test_step_response_figure_settles_at_the_dc_gain_and_the_check_draws_both_runs(linear):
    loop, op, model = linear
    lines = plot_step_response(model, duration=0.3).axes[0].get_lines()[:6]
    for line in lines:
        assert line.get_ydata()[0] == pytest.approx(0.0, abs=1e-9)
        assert line.get_ydata()[-1] == pytest.approx(1.0, abs=0.05)  # dc gain 1, overshoot a few %
    xi0 = grasp_perturbation(loop, op.x, np.array([1e-4, 0.0, 0.0]), np.zeros(3))
    predicted, nonlinear = model.predict(xi0, 10), nonlinear_response(loop, op, xi0, 10) @ model.C.T
    fig = plot_linear_check(model, predicted, nonlinear)
    x_nonlinear, x_linear = fig.axes[0].get_lines()[:2]
    np.testing.assert_allclose(x_nonlinear.get_ydata(), 1e6 * nonlinear[:, 0], rtol=1e-12)  # [µm]
    np.testing.assert_allclose(x_linear.get_ydata(), 1e6 * predicted[:, 0], rtol=1e-12)
    torque = linearize(loop, operating_point=op, input="joint_torque_disturbance", output="joint_torque")
    with pytest.raises(ValueError, match="object_pose"):
        plot_step_response(torque)
    with pytest.raises(ValueError, match="object_pose"):
        plot_linear_check(torque, predicted, nonlinear)


def test_a_non_equilibrium_operating_point_warns_and_still_linearises():
    loop = build_linearization_loop(ScenarioConfig())
    with pytest.warns(LinearizationWarning, match="not an equilibrium"):
        model = linearize(loop, settle_s=0.0)
    assert not model.is_equilibrium and model.operating_point.residual_norm > 1e-5
    assert np.all(np.isfinite(model.A))


@pytest.mark.slow
def test_cli_linearize_json_and_files(capsys, tmp_path):
    assert main(["linearize", "--json", "--no-margins", "--seed", "5", "--out", str(tmp_path),
                 "--sweep-kp", "10000", "--sweep-kd", "200,3000"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["seed"] == 5
    assert summary["stable"] is True and summary["time_domain"] == "discrete"
    assert summary["num_states"] == 54 == len(summary["eigenvalues"])
    assert summary["spectral_radius"] > 0 and summary["wall_time_s"] < 5.0
    assert summary["gain_sweep"]["unstable_gains"] == [[10000.0, 3000.0]]
    model = np.load(tmp_path / "linear_model.npz")
    assert model["A"].shape == (54, 54) and model["B"].shape == (54, 6)
    for name in ("eigenvalues.png", "bode.png", "stability_map.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0


def test_cli_linearize_bad_gain_is_one_line(capsys):
    assert main(["linearize", "--kd", "-1"]) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert err.startswith("cybhand: error:") and "gains.kd" in err and len(err.splitlines()) == 1
