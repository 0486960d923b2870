"""Hand descriptions (cybhand_drake.hands): shipped hands, a copied folder, bad descriptions, and the loop on F fingers.

The controller's kernels for a hand of F fingers are checked against the Drake path
(its Jacobians, ``CalcInverseDynamics``, Eq. 11 in AutoDiffXd's code evaluated in
float) on the three-finger hand, as tests/test_kernels.py does on the default one.
"""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from cybhand_drake.config import ScenarioConfig, SimulationConfig
from cybhand_drake.diagram import build_closed_loop, make_hand
from cybhand_drake.errors import ConfigError, ModelError
from cybhand_drake.hands import hand_path, load_hand, shipped_hands
from cybhand_drake.kernels import eq11, finger_kinematics, grasp_contacts, hand_inverse_dynamics, mapper_motion
from cybhand_drake.simulation import simulate
from cybhand_drake.systems.controller import ComputedTorqueController, ControlTerms
from cybhand_drake.systems.mapper import joint_motion

SHORT = SimulationConfig(duration=0.6, settle_s=0.2)


def scenario(hand: str, **grasp) -> ScenarioConfig:
    return ScenarioConfig.from_dict({"grasp": {"hand": hand, **grasp}, "simulation": SHORT.__dict__})


def copied(tmp_path, name: str = "cybhand") -> Path:
    """A copy of a shipped hand's folder; returns its hand.yaml."""
    folder = tmp_path / f"my_{name}"
    shutil.copytree(hand_path(name).parent, folder)
    return folder / "hand.yaml"


def rewrite(path: Path, change) -> Path:
    data = yaml.safe_load(path.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_shipped_hands_are_listed_and_load_by_name_folder_or_file():
    hands = shipped_hands()
    assert {"cybhand", "allegro", "three_finger"} <= set(hands)
    assert all(text for text in hands.values())
    by_name = load_hand("cybhand")
    assert load_hand(hand_path("cybhand")) == by_name == load_hand(hand_path("cybhand").parent)
    assert by_name.finger_names == ("finger_1", "finger_2", "finger_3", "finger_4")
    assert len(load_hand("three_finger").fingers) == 3
    with pytest.raises(ModelError, match="unknown hand 'nope'"):
        load_hand("nope")


@pytest.mark.parametrize("hand, fingers", [("cybhand", 4), ("three_finger", 3)])
def test_a_copy_of_a_shipped_folder_loaded_by_path_holds_the_45_mm_sphere(tmp_path, hand, fingers):
    """The description's paths are relative: the copy loads its own files and holds the sphere as the shipped hand does."""
    path = copied(tmp_path, hand)
    described = load_hand(path)
    assert described.model.parent == path.parent
    assert all(folder.is_relative_to(path.parent) for _, folder in described.packages)
    copy, shipped = (simulate(build_closed_loop(scenario(h, object="sphere:0.045"))) for h in (str(path), hand))
    assert copy.status == "ok", copy.message
    assert copy.metrics["min_active_contacts"] == fingers
    # A start-up of 0.2 s leaves the first transient in: 1.3 µm (cybhand), 1.2 µm (three_finger) measured.
    assert copy.metrics["rms_position_error_m"] < 3e-6
    assert copy.metrics["rms_position_error_m"] == pytest.approx(shipped.metrics["rms_position_error_m"], rel=1e-12)


def _replace_in_finger(path: Path, old: str, new: str) -> None:
    finger = path.parent / "cybhand_finger.sdf"
    text = finger.read_text()
    assert old in text, "the finger model changed: update this test"
    finger.write_text(text.replace(old, new))


BAD = [
    ("a tip link that does not exist", lambda d: d["fingers"][0].update(tip="finger_1::nowhere"),
     "tip link of finger 'finger_1' 'finger_1::nowhere' is not a link of the model"),
    ("one finger", lambda d: d.update(fingers=d["fingers"][:1]), "a hand needs at least 2 fingers, got 1"),
    ("a chain that does not reach its tip", lambda d: d["fingers"][1].update(tip="finger_1::distal"),
     "finger names and tip links must be distinct"),
    ("a palm the model lacks", lambda d: d["palm"].update(link="hand_base"), "palm link 'hand_base' is not a link of the model"),
    ("a tip link with too few joints", lambda d: d["fingers"][0].update(tip="finger_1::proximal"),
     "finger 'finger_1' has 2 revolute joints; a finger needs at least 3"),
    ("an unknown key", lambda d: d.update(thumb=1), "unknown keys ['thumb']"),
    ("a missing model file", lambda d: d.update(model="gone.sdf"), "model 'gone.sdf' not found"),
]


@pytest.mark.parametrize("what, change, says", BAD, ids=[b[0] for b in BAD])
def test_bad_descriptions_are_refused_in_one_line(tmp_path, what, change, says):
    path = rewrite(copied(tmp_path), change)
    with pytest.raises(ModelError) as caught:
        build_closed_loop(scenario(str(path)), build=False)
    message = str(caught.value)
    assert says in message and "\n" not in message, message


def test_a_prismatic_finger_joint_is_refused_in_one_line(tmp_path):
    path = copied(tmp_path)
    _replace_in_finger(path, '<joint name="distal_flexion" type="revolute">', '<joint name="distal_flexion" type="prismatic">')
    with pytest.raises(ModelError, match="joint 'distal_flexion' is prismatic; fingers take revolute joints only"):
        build_closed_loop(scenario(str(path)), build=False)


def test_a_tip_without_contact_geometry_is_refused_in_one_line(tmp_path):
    path = copied(tmp_path)
    finger = path.parent / "cybhand_finger.sdf"
    text, removed = re.subn(r'<collision name="tip_collision">.*?</collision>', "", finger.read_text(), flags=re.DOTALL)
    assert removed == 1, "the finger model changed: update this test"
    finger.write_text(text)
    with pytest.raises(ModelError, match="the tip link 'finger_1::distal' of finger 'finger_1' must have exactly one collision geometry, found 0"):
        build_closed_loop(scenario(str(path)), build=False)


def test_the_command_line_lists_hands_and_refuses_a_bad_one_in_one_line(tmp_path):
    listed = subprocess.run([sys.executable, "-m", "cybhand_drake.cli", "hands"], capture_output=True, text=True, check=True)
    assert {line.split()[0] for line in listed.stdout.splitlines()} >= {"cybhand", "allegro", "three_finger"}
    path = rewrite(copied(tmp_path), lambda d: d.update(fingers=d["fingers"][:1]))
    bad = subprocess.run([sys.executable, "-m", "cybhand_drake.cli", "simulate", "--hand", str(path), "--duration", "0.3",
                          "--settle", "0.1", "--quiet", "--out", str(tmp_path / "out")], capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2
    assert bad.stderr.strip().count("\n") == 0 and "at least 2 fingers" in bad.stderr, bad.stderr


def test_a_fault_on_a_finger_the_hand_lacks_is_refused_in_one_line():
    config = ScenarioConfig.from_dict({"grasp": {"hand": "three_finger"}, "faults": [{"kind": "finger_limp", "start": 0.1, "finger": 4}]})
    with pytest.raises(ConfigError, match="fault finger_limp names finger 4; hand 'three_finger' has 3 fingers"):
        build_closed_loop(config, build=False)


def test_the_default_network_is_refused_on_another_hand_in_one_line():
    config = ScenarioConfig.from_dict({"grasp": {"hand": "three_finger"}, "controller": "neural"})
    with pytest.raises(ConfigError, match="trained on hand 'cybhand', not on hand 'three_finger'; train one with cybhand train --hand three_finger"):
        build_closed_loop(config, build=False)


@pytest.fixture(scope="module")
def three():
    """(hand, grasp, a state near the grasp with motion) of the three-finger hand."""
    config = scenario("three_finger")
    hand, grasp = make_hand(config)
    rng = np.random.default_rng(3)
    x = np.r_[grasp.q, np.zeros(hand.nv)]
    x[hand.hand_q] += rng.normal(0.0, 0.02, hand.n)
    x[hand.nq :] = rng.normal(0.0, 0.05, hand.nv)
    return config, hand, grasp, x


def test_three_finger_kinematics_and_dynamics_kernels_match_drake(three):
    config, hand, grasp, x = three
    assert (hand.F, hand.J, hand.n) == (3, 3, 9)
    p = hand.parameters
    q, v = x[: hand.nq], x[hand.nq :]
    R_WB, p_WB, a_W, o_W = finger_kinematics(q, p.X_PF, p.axis, p.X_MB)
    p_WC, _, r, kappa = grasp_contacts(q, R_WB, p_WB, a_W, o_W, p.p_TipS, p.box, p.half_size)
    kinematics = hand.kinematics(x)
    np.testing.assert_allclose(p_WC, kinematics.contacts.p_WC, atol=1e-13)
    np.testing.assert_allclose(kappa, kinematics.kappa, atol=1e-13)
    vdot = np.random.default_rng(4).normal(0.0, 1.0, hand.n)
    inertial, gravity = hand_inverse_dynamics(R_WB, p_WB, a_W, o_W, v, vdot, *p.inertial[:5])
    plant, context = hand.plant, kinematics.context
    full = np.zeros(hand.nv)
    full[hand.hand_v] = vdot
    drake = plant.CalcInverseDynamics(context, full, MultibodyForces(plant))[hand.hand_v]
    np.testing.assert_allclose(inertial, drake, atol=1e-12)
    np.testing.assert_allclose(gravity, plant.CalcGravityGeneralizedForces(context)[hand.hand_v], atol=1e-12)
    # A finite-difference oracle for κ: the contact material point moves as κ_i Θ̇_i.
    frame, point = hand.tip_frames[0], kinematics.contacts.p_TipC[0]
    J = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, frame, point, hand.world_frame, hand.world_frame)
    np.testing.assert_allclose(J[:, hand.finger_v[0]], kappa[0], atol=1e-13)


def test_three_finger_mapper_and_eq11_kernels_match_the_drake_path(three):
    config, hand, grasp, x = three
    N, b = joint_motion(hand, hand.kinematics(x), x)
    compiled = mapper_motion(x, *hand.parameters.geometric, 1.0, 0.0)
    np.testing.assert_allclose(compiled, np.r_[N.ravel(), b], rtol=1e-10, atol=1e-12)
    controller = ComputedTorqueController(hand, config.gains, config.grasp.squeeze_force, config.control_period)
    rng = np.random.default_rng(5)
    reference = np.r_[x[hand.object_position_q] + rng.normal(0.0, 1e-3, 3), rng.normal(0.0, 0.05, 3), rng.normal(0.0, 0.01, 12)]
    integral = rng.normal(0.0, 1e-4, 6 + hand.n)
    stacked = eq11(x, reference, compiled, integral, *controller._kernel_args)
    terms, drake = ControlTerms.from_stacked(stacked), controller._eq11_terms(x, reference, N, b, integral)
    for name in ("grasp_map", "null_projector", "internal_force", "fingertip_force", "torque", "integral_gain_transposed"):
        np.testing.assert_allclose(getattr(terms, name), getattr(drake, name), rtol=1e-10, atol=1e-12, err_msg=name)
    assert terms.grasp_map.shape == (6, 9) and terms.null_projector.shape == (9, 9)
    # The internal forces lie in the (3F − 6) = 3-dimensional null space of G.
    assert np.linalg.matrix_rank(terms.null_projector, tol=1e-9) == 3
    np.testing.assert_allclose(terms.grasp_map @ terms.internal_force, 0.0, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["analytic", "dls"])
def test_the_three_finger_hand_tracks_the_paper_trajectory(controller):
    config = ScenarioConfig.from_dict({"grasp": {"hand": "three_finger"}, "controller": controller})
    result = simulate(build_closed_loop(config))
    assert result.status == "ok", result.message
    assert result.metrics["min_active_contacts"] == 3
    # 0.208 µm RMS measured (both mappers: away from singular postures damping is off).
    assert result.metrics["rms_position_error_m"] == pytest.approx(2.083e-7, rel=0.03)
