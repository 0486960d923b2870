"""The object's pose from the joints through a network's forward map (``sensing.filter_kinematics: network``).

The oracle is the nonlinear simulation: the pose :class:`JointOdometry` integrates from the
encoders' readings against the plant's own object pose, on the ideal hand whose model the
shipped network was taught by (its held-out error 0.24 %), with and without the encoders'
noise of ``realistic``.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from cybhand_drake.analysis.linearize import build_linearization_loop
from cybhand_drake.config import ScenarioConfig, SensingConfig
from cybhand_drake.diagram import build_closed_loop, make_hand
from cybhand_drake.errors import ConfigError
from cybhand_drake.estimation import ERROR_SIZE, MEMORY, NOISE
from cybhand_drake.grasp_math import quaternion_error
from cybhand_drake.network import load_checkpoint
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.systems.neural import default_checkpoint
from cybhand_drake.systems.object_filter import filter_settings
from cybhand_drake.systems.odometry import JointOdometry

pytestmark = pytest.mark.slow

#: The filter on the camera and the network's joint pose; everything else ideal.
NETWORK_FILTER = {"object_pose_source": "filter", "filter_kinematics": "network", "camera_position_noise": 5e-4,
                  "camera_orientation_noise": 0.01}  # fmt: skip


def _config(**sensing) -> ScenarioConfig:
    return ScenarioConfig(sensing=SensingConfig(**NETWORK_FILTER, **sensing))


@pytest.mark.parametrize("noise", [0.0, 0.002], ids=["exact readings", "2 mrad of encoder noise"])
def test_the_joint_pose_follows_the_object_the_plant_moves(noise):
    """Along 2 s of the paper's trajectory (the object moved 7 mm) the integrated pose stays within 2 % of the motion.

    With the readings' noise (σ 2 mrad, white per control step) the increments' mean must
    not drift: N⁺ taken at the new reading alone correlates with its noise and walks the
    pose off by 0.15 mm/s; the trapezoid rule's error stays that of the map, plus the
    noise of the reading now and of the first one, which the pose latches (bound 3σ
    through a 10 mm lever, for the two together).
    """
    loop = build_closed_loop(_config(joint_angle_noise=noise))
    odometry = loop.diagram.GetSubsystemByName("joint_odometry")
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    simulator = Simulator(loop.diagram, context)
    hand, plant = loop.hand, loop.plant
    start = plant.GetPositions(plant.GetMyContextFromRoot(context))[hand.object_position_q].copy()
    for t in (0.5, 1.0, 1.5, 2.0):
        simulator.AdvanceTo(t)
        q = plant.GetPositions(plant.GetMyContextFromRoot(context))
        pose = odometry.get_output_port().Eval(odometry.GetMyContextFromRoot(context))
        moved = np.linalg.norm(q[hand.object_position_q] - start)
        position_error = np.linalg.norm(pose[4:7] - q[hand.object_position_q])
        rotation_error = np.linalg.norm(quaternion_error(q[hand.object_quaternion_q], pose[0:4]))
        assert position_error < 0.02 * max(moved, 5e-3) + 3 * noise * 0.01, (t, position_error, moved)
        assert rotation_error < 2e-3 + 3 * noise, (t, rotation_error)
    assert moved > 5e-3  # the check saw the object move


def test_the_joint_pose_refuses_what_it_cannot_use(tmp_path):
    with pytest.raises(ConfigError, match="needs sensing.object_pose_source: filter"):
        SensingConfig(filter_kinematics="network", object_pose_source="camera")
    with pytest.raises(ConfigError, match="sensing.filter_kinematics"):
        SensingConfig(filter_kinematics="learned", object_pose_source="filter")
    with pytest.raises(ConfigError, match="not linearised"):
        build_linearization_loop(_config())
    config = _config()
    hand, _ = make_hand(config)
    network = load_checkpoint(default_checkpoint())
    with pytest.raises(ConfigError, match="'joint' features"):
        JointOdometry(hand, dataclasses.replace(network, features="eq14"), 1e-3)
    other = load_checkpoint(default_checkpoint("three_finger"))
    with pytest.raises(ConfigError, match="maps to 9 joints"):
        JointOdometry(hand, other, 1e-3)


def _network_loop_at_rest(scenario: str):
    """(config, loop, context at its initial conditions): the scenario's hand with the network's joint pose in the filter, exact readings."""
    config = resolve_scenario(scenario)
    config = dataclasses.replace(config, controller="neural", sensing=dataclasses.replace(config.sensing, filter_kinematics="network",
                                                                                          joint_angle_noise=0.0))  # fmt: skip
    loop = build_closed_loop(config)
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    return config, loop, context


def test_the_filter_starts_at_the_joint_pose_with_no_offset():
    """The odometry starts at the planned grasp's pose, the filter's own start: the offset between them is zero and known.

    On the miscalibrated hand (its encoders' offsets 0.02 rad, its links 3 % off) the
    model's contact distances would start off by the kinematic error; the joints' pose
    does not, so a prior that spread would let the camera's first frames pull the offset
    by their noise, and keep it when the camera goes.
    """
    _, loop, context = _network_loop_at_rest("miscalibrated")
    odometry, estimator = (loop.diagram.GetSubsystemByName(name) for name in ("joint_odometry", "object_filter"))
    joint_pose = odometry.get_output_port().Eval(odometry.GetMyContextFromRoot(context))[:7]
    memory = estimator.GetMyContextFromRoot(context).get_discrete_state(0).get_value()
    # (before the first update latches a reading the joints' pose is the start's itself)
    np.testing.assert_allclose(joint_pose[4:7], memory[MEMORY["pose"]][4:7], atol=1e-12)
    assert np.linalg.norm(quaternion_error(memory[MEMORY["pose"]][0:4], joint_pose[0:4])) < 1e-12
    offset_sd = np.sqrt(np.diag(memory[MEMORY["covariance"]].reshape(ERROR_SIZE, ERROR_SIZE))[12:18])
    assert np.all(offset_sd <= 1e-6), offset_sd


def test_the_joint_pose_latches_the_first_reading_so_what_it_reads_at_rest_is_no_motion():
    """On the unmodelled hand at rest, an encoder reads beyond its zero its periodic error (3 mrad per harmonic) and its
    joint's lag τ/k under the grasp's torque: not motion. At the start and two control steps on, the joints' pose is
    within 6 µm of the plant's object (measured 3.7 µm, as the grasp settles); started from the plant's angles and the
    zero offsets instead, it was 108 µm off from the start."""
    config, loop, context = _network_loop_at_rest("unmodelled")
    odometry = loop.diagram.GetSubsystemByName("joint_odometry")
    hand, plant = loop.hand, loop.plant
    simulator = Simulator(loop.diagram, context)
    simulator.Initialize()
    for step in (0, 1, 2):
        simulator.AdvanceTo(step * config.control_period)
        x = plant.GetPositions(plant.GetMyContextFromRoot(context))
        joint_pose = odometry.get_output_port().Eval(odometry.GetMyContextFromRoot(context))[4:7]
        np.testing.assert_allclose(joint_pose, x[hand.object_position_q], atol=6e-6)


def test_the_offset_walks_by_the_networks_own_measured_map_error(tmp_path):
    """The walk is ρ for the model's kinematics and for a network with no measurement; a network learned from logs brings its own.

    Its own: the held-out windows' position residual less the camera's noise, in
    quadrature, over their motion: √(0.25² − 0.2²) / 3 = 5 % for these numbers.
    """
    config = resolve_scenario("miscalibrated")
    hand, grasp = make_hand(config)
    rho = config.uncertainty.link_length_error + config.uncertainty.joint_offset_error
    network = load_checkpoint(default_checkpoint())
    assert network.map_relative_error is None
    record = {"held_out_residual_m_rad": [2.5e-4, 5e-3], "camera_sigma_m_rad": [2e-4, 4e-3], "held_out_motion_m_rad": [3e-3, 2e-2]}
    learned = dataclasses.replace(network, metadata={**network.metadata, "patterns": {**network.metadata["patterns"], "forward_map": record}})
    assert learned.map_relative_error == pytest.approx(0.05, rel=1e-12)
    path = learned.save(tmp_path / "learned.npz")
    walk = NOISE.index("offset_walk")
    for kinematics, checkpoint, expected in (("model", None, rho), ("network", None, rho), ("network", str(path), 0.05)):
        scenario = dataclasses.replace(config, checkpoint=checkpoint, controller="neural",
                                       sensing=dataclasses.replace(config.sensing, filter_kinematics=kinematics))  # fmt: skip
        assert filter_settings(scenario, hand, grasp).noise[walk] == pytest.approx(expected, rel=1e-12), kinematics
