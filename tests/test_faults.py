"""Faults as configuration: validated entries, no trace of them in a loop without faults, and each kind's effect and outcome."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import LogVectorOutput

from cybhand_drake.cli import EXIT_FAILED_RUN, main
from cybhand_drake.config import FAULT_KINDS, ScenarioConfig, SimulationConfig, load_scenario
from cybhand_drake.diagram import add_object_push, build_closed_loop
from cybhand_drake.errors import ConfigError
from cybhand_drake.kernels import eq11, terms
from cybhand_drake.simulation import simulate
from cybhand_drake.systems.controller import ComputedTorqueController, ControlTerms
from cybhand_drake.systems.mapper import joint_motion

SHORT = SimulationConfig(duration=0.8, settle_s=0.2)
START, END = 0.3, 0.5


def _config(*faults, **sections) -> ScenarioConfig:
    return ScenarioConfig.from_dict({"simulation": dataclasses.asdict(SHORT), **sections, "faults": list(faults)})


def _window(logs, column):
    """(values strictly inside the fault's window, values after it) of a log column."""
    t = logs["t [s]"].to_numpy()
    values = logs[column].to_numpy()
    return values[(t > START + 0.01) & (t < END - 0.01)], values[t > END + 0.05]


# -- configuration -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "entry, message",
    [
        ({"kind": "gremlin", "start": 0.1}, r"faults\[0\]: kind must be one of"),
        ({"start": 0.1}, r"faults\[0\]: a fault needs kind"),
        ({"kind": "push", "force": [0, 1, 0]}, r"faults\[0\]: a fault needs start"),
        ({"kind": "push", "start": 0.1}, r"a push fault needs force \[fx, fy, fz\] in N"),
        ({"kind": "push", "start": 0.1, "force": [0, 1]}, r"push force needs 3 values"),
        ({"kind": "finger_limp", "start": 0.1}, r"a finger_limp fault needs finger \(1 to the hand's fingers\)"),
        ({"kind": "finger_limp", "start": 0.1, "finger": 0}, r"finger_limp finger must be in \[1, 64\]"),
        ({"kind": "mass_change", "start": 0.1, "scale": 2.0, "finger": 1}, r"finger is not a setting of a mass_change"),
        ({"kind": "mass_change", "start": 0.1, "scale": -1.0}, r"mass_change scale must be positive"),
        ({"kind": "force_sensor_zero", "start": -0.1, "finger": 1}, r"start must not be negative"),
        ({"kind": "force_sensor_zero", "start": 0.1, "finger": 1, "duration": 0}, r"duration must be positive"),
        ({"kind": "push", "start": 0.1, "force": [0, 1, 0], "colour": "red"}, r"unknown key\(s\) \['colour'\]"),
        ({"kind": "camera_dropout", "start": 0.1}, r"camera_dropout needs a camera"),
        ({"kind": "encoder_dropout", "start": 0.1}, r"encoder_dropout needs encoders"),
        ("push", r"a fault must be a mapping"),
    ],
)
def test_malformed_faults_are_refused_in_one_line(entry, message):
    with pytest.raises(ConfigError, match=message) as err:
        _config(entry)
    assert "\n" not in str(err.value)


def test_faults_must_be_a_list_and_hold_one_push_at_most():
    with pytest.raises(ConfigError, match="faults must be a list"):
        ScenarioConfig.from_dict({"faults": {"kind": "push"}})
    push = {"kind": "push", "start": 0.1, "force": [0, 1, 0]}
    with pytest.raises(ConfigError, match="at most one push"):
        _config(push, push)


def test_faults_round_trip_through_a_file(tmp_path):
    config = _config({"kind": "finger_limp", "start": 0.2, "finger": 3},
                     {"kind": "push", "start": 0.1, "duration": 0.1, "force": [0, 0.3, 0]})  # fmt: skip
    path = tmp_path / "faults.yaml"
    config.save(path)
    assert config.to_dict()["faults"][0] == {"kind": "finger_limp", "start": 0.2, "finger": 3}  # only its settings
    assert load_scenario(path) == config
    assert config.faults[0].end == math.inf and config.faults[1].end == pytest.approx(0.2)


def test_a_loop_without_faults_has_none_of_their_systems(loop):
    """The ideal loop's metrics are checked by test_realism's regression anchor; here, that nothing was added."""
    assert ScenarioConfig().faults == ()
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert not {n for n in names if n.startswith(FAULT_KINDS) or n in ("active_fingers", "object_push")}
    assert not loop.controller.HasInputPort("active_fingers")
    assert loop.events == []


# -- the controller with a finger out of the grasp ------------------------------------------------
def test_three_finger_terms_balance_the_wrench_with_the_contacts_left(loop):
    hand = loop.hand
    controller = ComputedTorqueController(hand, ScenarioConfig().gains, 2.0, 1e-3, finger_mask=True)
    rng = np.random.default_rng(3)
    x = loop.initial_state()
    u_d = np.r_[x[16:19] + rng.normal(0.0, 1e-3, 3), rng.normal(0.0, 0.05, 3)]
    u_dot_d, u_ddot_d = rng.normal(0.0, 0.01, 6), rng.normal(0.0, 0.1, 6)
    N, b = joint_motion(hand, hand.kinematics(x), x)
    motion, integral = np.r_[N.ravel(), b], rng.normal(0.0, 1e-4, 18)
    args = (x, np.r_[u_d, u_dot_d, u_ddot_d], motion, integral, *controller._kernel_args)
    # All four in: bit for bit the terms of the controller without a mask.
    np.testing.assert_array_equal(eq11(*args, np.ones(4)), eq11(*args))
    for out in range(4):
        active = np.ones(4)
        active[out] = 0.0
        compiled = ControlTerms.from_stacked(eq11(*args, active), (4, 3))
        reference = controller._eq11_terms(x, np.r_[u_d, u_dot_d, u_ddot_d], N, b, integral, active)
        for name, _ in terms(4, 3):
            np.testing.assert_allclose(getattr(compiled, name), getattr(reference, name), atol=1e-12, rtol=1e-10, err_msg=name)
        rows = slice(3 * out, 3 * out + 3)
        G, G_pinv, P = compiled.grasp_map, compiled.pseudoinverse, compiled.null_projector
        np.testing.assert_allclose(G @ G_pinv, np.eye(6), atol=1e-12)  # the three contacts still span every wrench
        np.testing.assert_allclose(G @ P, 0.0, atol=1e-12)
        np.testing.assert_allclose(P @ P, P, atol=1e-12)
        assert np.all(G[:, rows] == 0) and np.all(P[rows] == 0) and np.all(P[:, rows] == 0)
        assert np.all(compiled.fingertip_force[rows] == 0) and np.all(compiled.torque[rows] == 0)
        # The three fingers' forces give the commanded wrench, and their squeeze φ_cd moves nothing.
        integral_force = controller._zi * np.repeat(active, 3) * integral[6:]
        phi_cd = compiled.internal_force
        np.testing.assert_allclose(G @ (compiled.fingertip_force - phi_cd - integral_force), compiled.object_wrench, atol=1e-12)
        np.testing.assert_allclose(G @ phi_cd, 0.0, atol=1e-12)
        assert np.linalg.norm(phi_cd) > 1.0  # 2 N per finger, projected


# -- each kind in the loop ---------------------------------------------------------------------
def _gate_log(config, system_name):
    """Run ``config``'s loop for SHORT.duration with a logger on a fault system's output: (times, values (n, k))."""
    loop = build_closed_loop(config, build=False)
    logger = LogVectorOutput(loop.builder.GetSubsystemByName(system_name).get_output_port(), loop.builder, 0.005)
    loop.build()
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    simulator = Simulator(loop.diagram, context)
    simulator.AdvanceTo(SHORT.duration)
    log = logger.FindLog(context)
    return log.sample_times(), log.data().T


def _held_then_free(times, values, columns):
    """Check that ``columns`` stay at one value inside the window and change before and after it."""
    inside = (times >= START) & (times < END)
    held = values[inside][:, columns]
    np.testing.assert_array_equal(held, np.broadcast_to(held[0], held.shape))
    for part in (times < START, times > END + 0.02):
        assert np.ptp(values[part][:, columns], axis=0).max() > 0


def _simulated(config):
    """simulate() of ``config``: the result, its metrics all finite numbers or None with a reason."""
    result = simulate(build_closed_loop(config))
    for key, value in result.metrics.items():
        if isinstance(value, float):
            assert math.isfinite(value), key
    assert len(result.logs) > 0
    return result


CAMERA = {"sensing": {"object_pose_source": "camera", "camera_rate_hz": 100.0, "camera_latency_s": 0.02}}
ENCODERS = {"sensing": {"joint_angle_resolution": 8.9e-5, "velocity_filter_hz": 20.0}}


def test_camera_dropout_freezes_every_camera_output_and_the_grasp_holds():
    config = _config({"kind": "camera_dropout", "start": START, "duration": END - START}, **CAMERA)
    times, values = _gate_log(config, "camera_dropout_0_frame")  # pose, matched estimate, time stamp
    _held_then_free(times, values, slice(None))
    result = _simulated(config)
    assert result.status == "ok"
    # 2.378 µm measured (deterministic: bit-reproducible on one machine, 3 % for other platforms).
    assert result.metrics["max_position_error_m"] == pytest.approx(2.377991e-06, rel=0.03)


def test_encoder_dropout_freezes_the_measured_joint_angles_and_the_grasp_holds():
    config = _config({"kind": "encoder_dropout", "start": START, "duration": END - START}, **ENCODERS)
    result = _simulated(config)
    logs = result.logs
    t = logs["t [s]"].to_numpy()
    measured = logs[[c for c in logs.columns if c.startswith("q_") and c.endswith("_measured [rad]")]].to_numpy()
    true = logs[[c for c in logs.columns if c.startswith("q_") and c.endswith("[rad]") and "measured" not in c]].to_numpy()
    inside = (t > START + 0.005) & (t < END)
    np.testing.assert_array_equal(measured[inside], np.broadcast_to(measured[inside][0], measured[inside].shape))
    assert np.ptp(true[inside], axis=0).max() > 1e-4  # the fingers moved while the readings stood still
    assert result.status in ("ok", "object_dropped")


@pytest.mark.parametrize("kind", ["force_sensor_stuck", "force_sensor_zero"])
def test_a_faulty_force_sensor_changes_only_its_fingers_channels(kind):
    config = _config({"kind": kind, "start": START, "duration": END - START, "finger": 2})
    times, values = _gate_log(config, f"{kind}_0")
    inside = (times >= START) & (times < END)
    if kind == "force_sensor_stuck":
        _held_then_free(times, values, slice(3, 6))
    else:
        assert np.all(values[inside][:, 3:6] == 0) and np.abs(values[~inside][:, 3:6]).max() > 1e-3
    others = np.r_[0:3, 6:12]
    assert np.ptp(values[inside][:, others], axis=0).max() > 0  # the other fingers read on


def test_a_stuck_force_sensor_is_held_through_and_a_zero_one_drops_the_object_with_its_log_kept():
    stuck = _simulated(_config({"kind": "force_sensor_stuck", "start": START, "finger": 2}))
    assert stuck.status == "ok" and stuck.metrics["min_active_contacts"] == 4
    zero = _simulated(_config({"kind": "force_sensor_zero", "start": START, "finger": 2},
                              simulation={**dataclasses.asdict(SHORT), "duration": 1.5}, grasp={"squeeze": "fixed"}))  # fmt: skip
    # Reading no force, the internal-force integral squeezes finger 2 ever harder until the object is pushed away:
    # within 1.5 s at a fixed 2 N squeeze (at the balanced 0.36 N the integral winds up 5.5 times slower: 13.2 s).
    assert zero.status == "object_dropped" and "mm from its reference" in zero.message
    assert START < zero.logs["t [s]"].iloc[-1] < 1.5


def test_a_limp_finger_gives_no_torque_and_three_fingers_hold_the_object():
    result = _simulated(_config({"kind": "finger_limp", "start": START, "finger": 2}))
    logs = result.logs
    t = logs["t [s]"].to_numpy()
    torque = logs[[c for c in logs.columns if c.startswith("tau_finger_2_") and "commanded" not in c]].to_numpy()
    assert np.all(torque[t >= START] == 0) and np.abs(torque[t < START]).max() > 1e-3
    assert result.status == "ok" and result.metrics["min_active_contacts"] == 3
    # 1.738 µm measured (deterministic: bit-reproducible on one machine, 3 % for other platforms).
    assert result.metrics["max_position_error_m"] == pytest.approx(1.737791e-06, rel=0.03)


def test_push_from_the_scenario_is_the_push_a_script_adds():
    force = [0.0, 0.3, 0.0]
    from_faults = _simulated(_config({"kind": "push", "start": START, "duration": END - START, "force": force}))
    loop = build_closed_loop(_config(), build=False)
    add_object_push(loop, force, START, END - START)
    by_hand = simulate(loop.build())
    np.testing.assert_array_equal(from_faults.logs.to_numpy(), by_hand.logs.to_numpy())
    assert from_faults.status == "ok" and from_faults.metrics["max_position_error_m"] > 1e-5


def test_mass_change_sets_the_simulated_mass_at_its_start_and_the_loop_leans_on_it():
    loop = build_closed_loop(_config({"kind": "mass_change", "start": START, "duration": END - START, "scale": 2.0}))
    body = loop.plant.get_body(loop.hand.object_body.index())
    context = loop.plant.CreateDefaultContext()
    m0 = body.get_mass(context)
    (t_jump, jump), (t_back, back) = loop.events
    assert (t_jump, t_back) == (START, pytest.approx(END))
    root = loop.diagram.CreateDefaultContext()
    jump(root)
    assert body.get_mass(loop.plant.GetMyContextFromRoot(root)) == pytest.approx(2.0 * m0, rel=1e-12)
    back(root)
    assert body.get_mass(loop.plant.GetMyContextFromRoot(root)) == pytest.approx(m0, rel=1e-12)
    changed = _simulated(loop.config)
    still = simulate(build_closed_loop(_config()))
    before = changed.logs["t [s]"].to_numpy() <= START
    np.testing.assert_array_equal(changed.logs.to_numpy()[before], still.logs.to_numpy()[before])
    inside, _ = _window(changed.logs, "position_error [m]")
    assert inside.max() > 1e-4 > still.metrics["max_position_error_m"]  # twice the weight sags the object
    assert changed.status == "ok"


def test_a_dropped_fault_run_exits_3_and_keeps_its_logs(tmp_path, capsys):
    out = tmp_path / "zero"
    scenario = tmp_path / "zero.yaml"  # at a fixed 2 N squeeze the zero sensor drops the object within 1.5 s
    scenario.write_text("base: fault_force_sensor_zero\ngrasp: {squeeze: fixed}\n")
    assert main(["simulate", "--quiet", "--scenario", str(scenario), "--out", str(out)]) == EXIT_FAILED_RUN
    assert "object_dropped" in capsys.readouterr().err
    assert (out / "logs.csv").is_file() and (out / "metrics.json").is_file()
