"""The object-state filter and the load identification: measurement models against finite
differences and Drake, the identification against a closed-form load, and the filter's
consistency in the closed loop."""

import dataclasses

import numpy as np
import pytest

from cybhand_drake.config import ScenarioConfig, SensingConfig, load_scenario
from cybhand_drake.diagram import build_closed_loop, make_hand
from cybhand_drake.errors import ConfigError
from cybhand_drake.estimation import MEMORY, fingertip_measurements, load_step, rolling_twist_map
from cybhand_drake.hands import load_hand
from cybhand_drake.grasp_math import grasp_map, quaternion_product, right_pseudoinverse, small_rotation_quaternion
from cybhand_drake.scenarios import scenario_path
from cybhand_drake.figures import object_estimate_figure
from cybhand_drake.metrics import NEES_BAND
from cybhand_drake.simulation import simulate
from cybhand_drake.systems.object_filter import filter_settings

#: The realistic hand, its controller believing the object-state filter and identifying the load.
FILTERED = {"object_pose_source": "filter", "identify_object": True}


@pytest.fixture(scope="module", params=["cybhand", "three_finger", "allegro"])
def grasped(request):
    """A hand of each shipped shape (4 × 3, 3 × 3, 4 × 4) at its planned grasp, with the filter's settings."""
    config = dataclasses.replace(ScenarioConfig.from_dict({"grasp": {"hand": request.param}}),
                                 sensing=SensingConfig(**FILTERED, joint_angle_noise=0.002, force_noise=0.05))  # fmt: skip
    hand, grasp = make_hand(config)
    settings = filter_settings(config, hand, grasp)
    return config, hand, grasp, settings


def _displaced(memory, dx):
    """The memory with its pose displaced by (δθ, δp) and its offset by (δb_θ, δb_p) (12,)."""
    m = memory.copy()
    q = quaternion_product(small_rotation_quaternion(dx[0:3]), m[0:4])
    m[0:4] = q / np.linalg.norm(q)
    m[4:7] += dx[3:6]
    m[13:19] += dx[6:12]
    return m


def test_contact_distance_jacobian_matches_finite_differences(grasped):
    """H of the F contact distances against central differences of the gaps, pose and offset alike."""
    _, hand, grasp, settings = grasped
    params = hand.parameters
    angles = grasp.q[hand.hand_q] + np.random.default_rng(0).normal(0, 0.01, hand.n)
    memory = settings.memory.copy()
    args = (settings.noise, *params.geometric, hand.geometry.tip_radius)
    H, gaps, variances = fingertip_measurements(memory, angles, *args)
    columns = np.r_[0:6, 12:18]  # the error state's pose and offset entries
    step = 1e-6
    numeric = np.empty((hand.F, 12))
    for k in range(12):
        dx = np.zeros(12)
        dx[k] = step
        plus = fingertip_measurements(_displaced(memory, dx), angles, *args)[1]
        minus = fingertip_measurements(_displaced(memory, -dx), angles, *args)[1]
        numeric[:, k] = (plus - minus) / (2 * step)
    np.testing.assert_allclose(H[:, columns], numeric, atol=1e-6)
    assert np.all(variances > 0)
    # At the planned grasp the spheres touch the object.
    assert np.max(np.abs(fingertip_measurements(memory, grasp.q[hand.hand_q], *args)[1])) < 1e-9


def test_rolling_twist_map_matches_drake(grasped):
    """M Θ̇ of the compiled map against the rolling twist through Drake's kinematics."""
    _, hand, grasp, settings = grasped
    rates = np.random.default_rng(1).normal(0, 0.2, hand.n)
    M = rolling_twist_map(settings.memory, grasp.q[hand.hand_q], *hand.parameters.geometric)
    x = np.r_[grasp.q, np.zeros(hand.nv)]
    u_dot = hand.rolling_twist(x, rates)  # (v_WO, ω_WO)
    np.testing.assert_allclose(M @ rates, np.r_[u_dot[3:], u_dot[:3]], atol=1e-12)


def test_load_identification_recovers_a_held_load(grasped):
    """Contact torques of a still object of known mass and centre of mass: θ converges to them."""
    config, hand, grasp, settings = grasped
    params = hand.parameters
    x = np.r_[grasp.q, np.zeros(hand.nv)]
    kinematics = hand.kinematics(x)
    r, kappa = kinematics.contacts.r, kinematics.kappa
    mass, com = 0.065, np.array([0.002, -0.001, 0.0])
    g = np.asarray(hand.gravity)
    # The fingertips hold the weight and its moment about O, plus a squeeze in the null space of G.
    G = grasp_map(r)
    wrench = np.r_[-mass * g, -np.cross(com * mass, g)]
    P = np.eye(3 * hand.F) - right_pseudoinverse(G) @ G
    phi = right_pseudoinverse(G) @ wrench + P @ (-np.ravel(kinematics.contacts.n_W))
    tau = -np.concatenate([kappa[i].T @ phi[3 * i : 3 * i + 3] for i in range(hand.F)])  # on the fingers
    memory = settings.memory.copy()
    angles = grasp.q[hand.hand_q]
    for _ in range(200):
        memory = load_step(memory, config.control_period, angles, tau, settings.noise, g, *params.geometric)
    load = memory[MEMORY["load"]]
    np.testing.assert_allclose(load[0], mass, rtol=1e-3)
    # Held against gravity, c_z makes no moment: only the horizontal components are seen.
    np.testing.assert_allclose(load[1:3] / load[0], com[:2], atol=2e-5)
    # Each fingertip's pressing force (for the contact distances' penetration): its force against the outward normal.
    pressing = -(np.reshape(phi, (hand.F, 3)) * kinematics.contacts.n_W).sum(axis=1)
    np.testing.assert_allclose(memory[MEMORY["normal_forces"]], pressing, atol=1e-9)


def test_filter_settings_refused_where_they_cannot_hold():
    with pytest.raises(ConfigError, match="identify_object needs"):
        SensingConfig(identify_object=True, object_pose_source="camera")
    with pytest.raises(ConfigError, match="identify_object must be"):
        SensingConfig(identify_object="yes", object_pose_source="filter")
    ScenarioConfig.from_dict({"sensing": FILTERED, "faults": [{"kind": "camera_dropout", "start": 1.0}]})


@pytest.mark.parametrize("hand", ["cybhand", "three_finger"])
def test_filter_is_consistent_and_identifies_the_load_in_the_realistic_loop(hand):
    """The realistic hand (which believes the filter): NEES in its χ² band, the load found, the estimate within 0.25 mm."""
    base = load_scenario(scenario_path("realistic"))
    assert base.sensing.object_pose_source == "filter" and base.sensing.identify_object
    config = dataclasses.replace(base, simulation=dataclasses.replace(base.simulation, duration=1.5),
                                 grasp=dataclasses.replace(base.grasp, hand=hand))  # fmt: skip
    result = simulate(build_closed_loop(config))
    m = result.metrics
    assert m["status"] == "ok" and m["min_active_contacts"] == len(load_hand(hand).fingers)
    # The filter is somewhat optimistic at the shipped gains (the rate filter's lag in the rolling twist
    # is not modelled): measured 0.95 over the shipped 5 s run; this shorter one is held to 0.6.
    assert m["estimate_consistency"] >= 0.6, m["estimate_consistency"]
    # The mass is seen through Σφ, whose error holds the kinematic error's share of the 2 N squeeze
    # (ρ times it, a finger, against the 0.64 N weight): within 5 % on the default hand. The three-finger
    # hand's fingers reach 2.3 times as far, and its planned grasp touches the sphere 4.7° below the
    # equator, where the fingertips hardly see the object's height (measured 18.7 %: within 20 %).
    assert abs(m["identified_object_mass_kg"] - 0.065) < {"cybhand": 0.05, "three_finger": 0.20}[hand] * 0.065
    # The centre of mass is seen through the measured moments, whose error is the hand's 1 % kinematic
    # error acting on the 2 N squeeze (0.3 mN m a finger against 1.3 mN m for a 2 mm offset): within 3 mm
    # on the default hand, whose fingers reach 59 mm; the three-finger hand's reach 133 mm, 2.3 times the error.
    assert abs(m["identified_object_com_m"][0] - 0.002) < {"cybhand": 0.003, "three_finger": 0.007}[hand]
    assert m["pose_estimate_rms_error_m"] < 2.5e-4, m["pose_estimate_rms_error_m"]
    nees = result.logs["pose_estimate_nees [-]"].to_numpy()
    assert np.all(np.isfinite(nees)) and NEES_BAND[0] < np.median(nees) < NEES_BAND[1]
    # The estimate's figure: the errors the metrics count, inside the ±3σ band most of the time.
    logs = result.logs[result.logs["t [s]"] >= config.simulation.settle_s]
    inside = np.abs(logs["p_WO_x_estimate_error [m]"]) <= 3 * logs["sigma_p_WO_x_estimated [m]"]
    assert inside.mean() > 0.9
    assert object_estimate_figure(result.logs, config.simulation.settle_s) is not None


def test_steady_gain_filter_keeps_no_covariance():
    """Built for linearisation the filter's state is its nominal estimate alone (the realistic loop's
    linear model is checked against the nonlinear loop in test_realism)."""
    from cybhand_drake.analysis.linearize import build_linearization_loop

    loop = build_linearization_loop(load_scenario(scenario_path("realistic")))
    system = loop.diagram.GetSubsystemByName("object_filter")
    context = system.CreateDefaultContext()
    assert context.get_discrete_state(0).size() == MEMORY["time"].stop + 4  # and the four pressing forces
    assert system.GetOutputPort("estimate").size() == MEMORY["time"].stop + 4 + 4


def test_the_process_model_is_the_acceleration_the_object_has():
    """The prediction's acceleration (the commanded ü_c through the delay and motor lag) against the nonlinear simulation.

    Over 15 ms windows of the realistic loop (1.5 s), the object's true acceleration (the
    difference of its logged velocity) follows what the filter held over the same
    windows: correlated (r > 0.9 on each axis; measured 0.96–0.98, and 0.7 for the
    same windows 5 ms early) and its residual (measured 0.13–0.17 m/s²) well inside the
    process noise the filter assumes (√(F (σ_f² + (ρ s)²)) / m, 1.8 m/s² on this object).
    """
    base = load_scenario(scenario_path("realistic"))
    config = dataclasses.replace(base, simulation=dataclasses.replace(base.simulation, duration=1.5))
    loop = build_closed_loop(config, build=False)
    port = loop.builder.GetSubsystemByName("object_filter").GetOutputPort("estimate")
    select = np.zeros((3, port.size()))
    select[:, MEMORY["acceleration"].start : MEMORY["acceleration"].start + 3] = np.eye(3)
    from pydrake.systems.primitives import MatrixGain

    gain = loop.builder.AddSystem(MatrixGain(select))
    loop.builder.Connect(port, gain.get_input_port())
    loop.log_port("held", gain.get_output_port(), [f"a_held_{axis} [m/s^2]" for axis in "xyz"])
    result = simulate(loop.build())
    assert result.status == "ok"
    logs = result.logs[result.logs["t [s]"] >= config.simulation.settle_s]
    h = config.simulation.log_period
    settings = filter_settings(config, loop.hand, loop.grasp)
    sigma_f, rho, squeeze = settings.noise[4], settings.noise[3], settings.noise[8]
    process = np.sqrt(loop.hand.F * (sigma_f**2 + (rho * squeeze) ** 2)) / 0.065
    for axis in "xyz":
        v = logs[f"v_WO_{axis} [m/s]"].to_numpy()
        held = logs[f"a_held_{axis} [m/s^2]"].to_numpy()
        # A logged sample holds the acceleration that acted over the plant's last step (the
        # filter's output reads it at the log's time): over the window (t_i, t_i+3] it is the
        # samples after t_i.
        true = (v[3:] - v[:-3]) / (3 * h)
        window = (held[1:-2] + held[2:-1] + held[3:]) / 3
        r = np.corrcoef(true, window)[0, 1]
        assert r > 0.9, (axis, r)
        assert np.std(true - window) < 0.25 * process, (axis, np.std(true - window), process)


def test_a_noiseless_camera_ends_its_run_with_a_status_and_its_singular_covariance_gives_no_nees():
    """With the camera's noise at zero the filter's covariance turns singular: the run ends with its status and logs (it
    drops the object at 0.31 s, as it does with 1e-5 m of noise: the filter does not hold a camera far more precise than
    the shipped 0.5 mm), and the NEES of those samples is NaN rather than a LinAlgError from inside the logs."""
    base = load_scenario(scenario_path("realistic"))
    sensing = dataclasses.replace(base.sensing, camera_position_noise=0.0, camera_orientation_noise=0.0)
    config = dataclasses.replace(base, sensing=sensing, simulation=dataclasses.replace(base.simulation, duration=1.0))
    result = simulate(build_closed_loop(config))
    assert result.status in ("ok", "object_dropped") and "\n" not in result.message
    nees = result.logs["pose_estimate_nees [-]"].to_numpy()
    assert np.isnan(nees).any() and np.isfinite(nees).any()
