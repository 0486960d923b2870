"""Figures: the plotted lines are the logged quantities, recomputed here from the raw columns."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from cybhand_drake import figures
from cybhand_drake.config import SimulationConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.errors import ResultsError
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.metrics import CONTACT_THRESHOLD, compute_metrics
from cybhand_drake.simulation import simulate

DURATION = 0.6  # [s], long enough to pass a 0.2 s settle window
SETTLE = 0.2  # [s]
FINGERS = ("finger_1", "finger_2", "finger_3", "finger_4")
JOINTS = ("abduction", "proximal_flexion", "distal_flexion")


@pytest.fixture(scope="module")
def run(loop):
    """(logs, mu) of a short run of the paper's scenario."""
    result = simulate(loop, duration=DURATION)
    assert result.status == "ok", result.message
    return result.logs, loop.hand.geometry.mu


def _lines(ax):
    return {line.get_label(): line for line in ax.get_lines()}


def _assert_line(line, x, y, rtol=1e-12, atol=0.0):
    np.testing.assert_allclose(line.get_xdata(), x, rtol=0, atol=0)
    np.testing.assert_allclose(line.get_ydata(), y, rtol=rtol, atol=atol)


def test_joint_displacements_are_angles_relative_to_the_grasp_in_degrees(run):
    logs, _ = run
    fig = figures.joint_displacement_figure(logs)
    assert len(fig.axes) == 4
    t = logs["t [s]"].to_numpy()
    for ax, finger in zip(fig.axes, FINGERS):
        assert ax.get_title() == finger.replace("_", " ")
        lines = _lines(ax)
        assert sorted(lines) == sorted(j.replace("_", " ") for j in JOINTS)
        for joint in JOINTS:
            q = logs[f"q_{finger}_{joint} [rad]"].to_numpy()
            _assert_line(lines[joint.replace("_", " ")], t, (q - q[0]) * 180 / np.pi)
    assert "[deg]" in fig.axes[0].get_ylabel() and fig.axes[2].get_xlabel() == "time [s]"
    # The grasp moves: some joint turns by more than a tenth of a degree in 0.6 s.
    assert max(np.max(np.abs(line.get_ydata())) for ax in fig.axes for line in ax.get_lines()) > 0.1


def test_joint_torques_of_an_ideal_loop_are_one_line_a_joint_commanded_and_applied_alike(run):
    logs, _ = run
    fig = figures.joint_torque_figure(logs)
    t = logs["t [s]"].to_numpy()
    for ax, finger in zip(fig.axes, FINGERS):
        lines = _lines(ax)
        assert sorted(lines) == sorted(j.replace("_", " ") for j in JOINTS)
        for joint in JOINTS:
            commanded = logs[f"tau_{finger}_{joint}_commanded [N*m]"]
            np.testing.assert_array_equal(commanded, logs[f"tau_{finger}_{joint} [N*m]"])  # no actuation model
            _assert_line(lines[joint.replace("_", " ")], t, commanded)
    assert "[N·m]" in fig.axes[0].get_ylabel() and "applied as commanded" in fig.get_suptitle()


@pytest.fixture(scope="module")
def realistic_logs():
    """Logs of 0.3 s of the realistic scenario: its 3 ms command hold, one period of delay and 50 Hz motors."""
    config = dataclasses.replace(resolve_scenario("realistic"), simulation=SimulationConfig(duration=0.3, settle_s=0.1))
    result = simulate(build_closed_loop(config))
    assert result.status == "ok", result.message
    return result.logs


def test_joint_torques_are_the_commanded_torques_with_the_applied_ones_beside_them(realistic_logs):
    logs = realistic_logs
    fig = figures.joint_torque_figure(logs)
    t = logs["t [s]"].to_numpy()
    for ax, finger in zip(fig.axes, FINGERS):
        lines = _lines(ax)
        assert sorted(lines) == sorted(f"{j.replace('_', ' ')} {kind}" for j in JOINTS for kind in ("commanded", "applied"))
        for joint in JOINTS:
            commanded = logs[f"tau_{finger}_{joint}_commanded [N*m]"].to_numpy()
            applied = logs[f"tau_{finger}_{joint} [N*m]"].to_numpy()
            # The actuation stands between: the applied torque lags the command by a few mN·m
            # (2.6–6.4 mN·m at most per joint in this run, against commands of up to 0.12 N·m).
            assert np.abs(commanded - applied).max() > 1e-3
            command_line, applied_line = lines[f"{joint.replace('_', ' ')} commanded"], lines[f"{joint.replace('_', ' ')} applied"]
            _assert_line(command_line, t, commanded)
            _assert_line(applied_line, t, applied)
            assert (command_line.get_linestyle(), applied_line.get_linestyle()) == ("-", "--")
    assert "commanded by the controller (solid)" in fig.get_suptitle() and "applied by the actuators (dashed)" in fig.get_suptitle()


def test_object_error_lines_equal_errors_recomputed_from_the_pose_columns(run):
    logs, _ = run
    fig = figures.object_error_figure(logs, settle_s=SETTLE)
    position, rate, angle, angular_rate = fig.axes[:4]
    t = logs["t [s]"].to_numpy()
    for ax, axis in ((position, "xyz"), (rate, "xyz"), (angular_rate, "xyz")):
        assert sorted(k for k in _lines(ax)) == list(axis)
    for a in "xyz":
        e = logs[f"p_WO_{a}_desired [m]"].to_numpy() - logs[f"p_WO_{a} [m]"].to_numpy()
        _assert_line(_lines(position)[a], t, 1e6 * e, rtol=1e-9, atol=1e-9)
        e_dot = logs[f"v_WO_{a}_desired [m/s]"].to_numpy() - logs[f"v_WO_{a} [m/s]"].to_numpy()
        _assert_line(_lines(rate)[a], t, 1e6 * e_dot, rtol=1e-9, atol=1e-9)
    # Orientation error, by an independent route: the angle of the axis-angle of R_d Rᵀ.
    quat = logs[[f"quat_WO_{c} [-]" for c in "wxyz"]].to_numpy()
    rpy_d = logs[[f"{c}_desired [rad]" for c in ("roll", "pitch", "yaw")]].to_numpy()
    expected = [
        (RollPitchYaw(r).ToRotationMatrix() @ RotationMatrix(Quaternion(q / np.linalg.norm(q))).inverse())
        .ToAngleAxis()
        .angle()
        for q, r in zip(quat, rpy_d)
    ]
    _assert_line(_lines(angle)["angle"], t, 1e6 * np.array(expected), rtol=0, atol=1e-2)  # [µrad]
    assert "[µm]" in position.get_ylabel() and "[µm/s]" in rate.get_ylabel() and "[µrad]" in angle.get_ylabel()
    # The y-limits fit the data after start-up (the start-up transient is larger).
    after = t >= SETTLE
    for ax in (position, rate):
        lo, hi = ax.get_ylim()
        for line in ax.get_lines():
            y = np.asarray(line.get_ydata())[after]
            assert lo <= y.min() and y.max() <= hi


def test_object_velocity_shows_desired_and_actual_twist(run):
    logs, _ = run
    fig = figures.object_velocity_figure(logs)
    linear, angular = fig.axes
    t = logs["t [s]"].to_numpy()
    for ax, kind, unit, scale in ((linear, "v_WO", "[m/s]", 1e3), (angular, "w_WO", "[rad/s]", 1.0)):
        lines = _lines(ax)
        assert len(lines) == 6
        for a in "xyz":
            _assert_line(lines[f"{a} desired"], t, scale * logs[f"{kind}_{a}_desired {unit}"])
            _assert_line(lines[f"{a} actual"], t, scale * logs[f"{kind}_{a} {unit}"])
    assert "[mm/s]" in linear.get_ylabel() and "[rad/s]" in angular.get_ylabel()


def test_friction_cones_and_ratio(run):
    logs, mu = run
    fig = figures.friction_cone_figure(logs, mu)
    cones, ratio_ax = fig.axes[:4], fig.axes[4]
    for ax, finger in zip(cones, FINGERS):
        lines = _lines(ax)
        boundary = lines[f"μ·f_n, μ = {mu:.2f}"]
        x, y = np.asarray(boundary.get_xdata()), np.asarray(boundary.get_ydata())
        np.testing.assert_allclose(y, mu * x, rtol=1e-12)
        f_n = logs[f"f_{finger}_normal [N]"].to_numpy()
        f_t = logs[f"f_{finger}_tangential [N]"].to_numpy()
        force = lines["f_t vs f_n"]
        np.testing.assert_array_equal(force.get_xdata(), f_n)
        np.testing.assert_array_equal(force.get_ydata(), f_t)
        assert ax.get_xlabel() == "normal force f_n [N]"
    t = logs["t [s]"].to_numpy()
    for finger in FINGERS:
        f_n = logs[f"f_{finger}_normal [N]"].to_numpy()
        f_t = logs[f"f_{finger}_tangential [N]"].to_numpy()
        expected = np.where(f_n > CONTACT_THRESHOLD, f_t / (mu * np.where(f_n > 0, f_n, 1.0)), np.nan)
        line = _lines(ratio_ax)[finger.replace("_", " ")]
        _assert_line(line, t, expected, rtol=1e-12)
        # The grasp holds: every fingertip force stays strictly inside its cone.
        assert np.nanmax(line.get_ydata()) < 1.0
    np.testing.assert_array_equal(_lines(ratio_ax)["cone boundary (slip)"].get_ydata(), [1.0, 1.0])


def test_comparison_overlays_runs_with_their_rms_error(run, loop):
    logs, _ = run
    worse = logs.copy()
    for a in "xyz":
        worse[f"p_WO_{a} [m]"] += 3e-6
    worse["position_error [m]"] = np.linalg.norm(
        worse[[f"p_WO_{a}_desired [m]" for a in "xyz"]].to_numpy() - worse[[f"p_WO_{a} [m]" for a in "xyz"]].to_numpy(),
        axis=1,
    )
    settle = loop.config.simulation.settle_s
    fig = figures.position_error_comparison_figure({"analytic": logs, "neural": worse}, settle_s=settle)
    (ax,) = fig.axes
    assert ax.get_yscale() == "log" and "[µm]" in ax.get_ylabel()
    lines = ax.get_lines()
    assert [line.get_label().split(" ")[0] for line in lines] == ["analytic", "neural"]
    for line, frame in zip(lines, (logs, worse)):
        p_d = frame[[f"p_WO_{a}_desired [m]" for a in "xyz"]].to_numpy()
        p = frame[[f"p_WO_{a} [m]" for a in "xyz"]].to_numpy()
        error = 1e6 * np.linalg.norm(p_d - p, axis=1)
        y = np.asarray(line.get_ydata())
        shown = np.isfinite(y)
        np.testing.assert_allclose(y[shown], error[shown], rtol=1e-9)
        assert np.all(error[~shown] == 0)  # only exact zeros are left off the log axis
    # The RMS in the legend is the run's metric, over the same settle window.
    rms = compute_metrics(logs, loop, wall_time=1.0, status="ok")["rms_position_error_m"]
    assert f"RMS {1e6 * rms:.3g} µm for t ≥ {settle:g} s" in lines[0].get_label()


def test_save_figures_writes_readable_pngs(run, tmp_path):
    logs, mu = run
    paths = figures.save_figures(logs, tmp_path / "figures", mu=mu, settle_s=SETTLE)
    # The ideal loop has no object-state filter, so no figure of its estimate.
    assert sorted(p.name for p in paths) == sorted(f"{name}.png" for name in figures.FIGURES if name != "object_estimate")
    for path in paths:
        header = path.read_bytes()[:24]
        assert header[:8] == b"\x89PNG\r\n\x1a\n"
        width, height = int.from_bytes(header[16:20], "big"), int.from_bytes(header[20:24], "big")
        assert width >= 1000 and height >= 500, (path.name, width, height)


@pytest.mark.parametrize(
    "draw, column, needle",
    [
        (figures.joint_displacement_figure, "q_finger_2_distal_flexion [rad]", "'q_finger_2_<joint> [rad]' per joint of finger_2 (3 or more), found 2"),
        (figures.joint_torque_figure, "tau_finger_4_abduction [N*m]", "'tau_finger_4_<joint> [N*m]' per joint of finger_4 (3 or more), found 2"),
        (figures.joint_torque_figure, "tau_finger_1_distal_flexion_commanded [N*m]", "'tau_finger_1_distal_flexion_commanded [N*m]'"),
        (lambda logs: figures.object_error_figure(logs), "v_WO_y_desired [m/s]", "'v_WO_y_desired [m/s]'"),
        (figures.object_velocity_figure, "w_WO_z [rad/s]", "'w_WO_z [rad/s]'"),
        (lambda logs: figures.friction_cone_figure(logs, 1.0), "f_finger_3_tangential [N]", "'f_finger_3_tangential [N]'"),
        (lambda logs: figures.position_error_comparison_figure({"a": logs}), "position_error [m]", "'position_error [m]'"),
        (figures.object_velocity_figure, "t [s]", "'t [s]'"),
    ],
)
def test_missing_column_is_a_results_error_naming_it(run, draw, column, needle):
    logs, _ = run
    with pytest.raises(ResultsError) as err:
        draw(logs.drop(columns=[column]))
    assert needle in str(err.value) and len(str(err.value).splitlines()) == 1


def test_bad_arguments_are_results_errors(run, tmp_path):
    logs, _ = run
    with pytest.raises(ResultsError, match="does not exist"):
        figures.save_figures(logs, tmp_path / "missing" / "figures", mu=1.0)
    (tmp_path / "file").write_text("")
    with pytest.raises(ResultsError, match="is a file"):
        figures.save_figures(logs, tmp_path / "file", mu=1.0)
    with pytest.raises(ResultsError, match="mu must be positive"):
        figures.friction_cone_figure(logs, 0.0)
    with pytest.raises(ResultsError, match="no runs"):
        figures.position_error_comparison_figure({})
