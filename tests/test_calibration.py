"""Kinematic calibration: its model against Drake's, the exploration against finite
differences, a calibration applied where the controller reads, bad data refused in one
line, and the whole path (collect, truth deleted, calibrate) on a simulated hand."""

import dataclasses
import json
import shutil

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation
from pydrake.systems.framework import DiagramBuilder

from cybhand_drake.calibration import (
    CAMERA_COLUMNS,
    SENSORS,
    TRUTH,
    TRUTH_META,
    Calibration,
    calibrate,
    collect,
    comparison_table,
    link_slots,
    load_calibration,
    parameter_names,
    tip_centres,
)
from cybhand_drake.cli import main
from cybhand_drake.config import ScenarioConfig, UncertaintyConfig
from cybhand_drake.diagram import build_closed_loop, make_hand
from cybhand_drake.errors import ConfigError
from cybhand_drake.learning.from_logs import fit_forward_map
from cybhand_drake.network import load_checkpoint
from cybhand_drake.hands import contact_geometry, hand_path, link_body
from cybhand_drake.models import link_lengths, make_plant, model_digest
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.systems.neural import default_checkpoint
from cybhand_drake.systems.trajectory import ExplorationReference
from urdf_export import export_urdf

ERRORS = np.array([0.03, -0.02, -0.025, 0.04, 0.01, -0.035, 0.02, 0.015])


def _calibration(errors=ERRORS, offsets=np.linspace(-0.02, 0.02, 12), object_name="sphere") -> Calibration:
    links, joints = parameter_names(make_hand(ScenarioConfig())[0])
    return Calibration(
        link_length_error=tuple(errors), link_length_sd=(0.001,) * 8, joint_offset=tuple(offsets),
        joint_offset_sd=(0.001,) * 12, residual_rms_m=(5e-4,) * 4, nominal_residual_rms_m=(1e-3,) * 4, link_names=tuple(links),
        joint_names=tuple(joints), frames=100, model=model_digest(object_name), object=object_name, source="test",
    )  # fmt: skip


def _finger_errors(hand, errors):
    """Each finger's (its link-length errors, the slots they scale) of the hand's errors, finger by finger."""
    slots, out, k = link_slots(hand), [], 0
    for scaled in slots:
        out.append((errors[k : k + len(scaled) + 1], scaled))
        k += len(scaled) + 1
    return out


@pytest.mark.parametrize("name", ["cybhand", "three_finger", "allegro", "allegro_joint_off_its_link", "urdf"])
def test_the_calibrations_fingertips_are_drakes_on_the_sdf_with_those_lengths(name, tmp_path):
    """tip_centres(nominal, θ, e) against a Drake plant loaded from the model with the link lengths × (1 + e), on each kind of model.

    Included finger models (cybhand, three_finger), one SDF file (allegro; and a copy whose
    joint_2 sits 5 mm from its child link's origin, which moves with the link), a URDF
    (the three-finger hand written out as one, tests/urdf_export.py).
    """
    if name == "urdf":
        name = str(export_urdf("three_finger", tmp_path / "urdf"))
    if name == "allegro_joint_off_its_link":
        folder = tmp_path / "allegro"
        shutil.copytree(hand_path("allegro").parent, folder)
        model = folder / "allegro_hand_description" / "sdf" / "allegro_hand_description_right.sdf"
        text = model.read_text()
        head, tail = text.split('<joint name="joint_2" type="revolute">', 1)
        model.write_text(head + '<joint name="joint_2" type="revolute"><pose>0 0 0.005 0 0 0</pose>' + tail)
        name = str(folder / "hand.yaml")
    config = ScenarioConfig.from_dict({"grasp": {"hand": name}})
    hand, grasp = make_hand(config)
    errors = np.random.default_rng(1).uniform(-0.04, 0.04, link_lengths(name))
    plant, scene_graph = make_plant(config.plant, "sphere", DiagramBuilder(), UncertaintyConfig(link_length_error=tuple(errors)), hand=name)
    context = plant.CreateDefaultContext()
    inspector = scene_graph.model_inspector()
    rng = np.random.default_rng(0)
    thetas = grasp.q_hand + rng.normal(0.0, 0.2, (5, hand.n))
    padded = np.array([hand.padded(theta) for theta in thetas])
    for i, (finger, (finger_errors, scaled)) in enumerate(zip(hand.description.fingers, _finger_errors(hand, errors))):
        tip = link_body(plant, hand.description, finger.tip, "tip")
        gid = contact_geometry(plant, inspector, hand.description, finger)
        p_TipS = inspector.GetPoseInFrame(gid).translation().reshape(3, 1)
        drake = []
        for theta in thetas:
            q = plant.GetPositions(context)
            q[: hand.n] = theta
            plant.SetPositions(context, q)
            drake.append(plant.CalcPointsPositions(context, tip.body_frame(), p_TipS, plant.world_frame())[:, 0])
        ours = tip_centres(hand.parameters, i, padded[:, hand.J * i : hand.J * (i + 1)], finger_errors, scaled)
        np.testing.assert_allclose(ours, np.array(drake), atol=1e-12)
        assert np.abs(ours - tip_centres(hand.parameters, i, padded[:, hand.J * i : hand.J * (i + 1)])).max() > 1e-5  # the errors count


def test_exploration_rates_are_the_derivatives_of_its_poses():
    segments = [{"kind": "sinusoid", "amplitude": [0.01, 0, 0.005, 0.02, 0, 0], "period": 2.0},
                {"kind": "displacement", "amplitude": [0, 0.008, 0, 0, 0.05, -0.03], "period": 3.0}]  # fmt: skip
    reference = ExplorationReference(np.arange(6.0), segments)
    assert reference.duration == 5.0
    h = 1e-6
    for t in (0.3, 1.7, 2.4, 4.9):
        u, u_dot, u_ddot = reference(t)
        np.testing.assert_allclose(u_dot, (reference(t + h)[0] - reference(t - h)[0]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(u_ddot, (reference(t + h)[1] - reference(t - h)[1]) / (2 * h), atol=1e-6)
    # Each segment returns to rest; after the last one the pose stays there.
    np.testing.assert_allclose(reference(2.0)[0], np.arange(6.0), atol=1e-15)
    np.testing.assert_allclose(reference(7.0)[0], np.arange(6.0))
    assert not np.any(reference(7.0)[1])


def test_a_calibration_reaches_the_controllers_model_and_its_encoder_readings(tmp_path):
    path = _calibration().save(tmp_path / "calibration.yaml")
    assert load_calibration(path) == _calibration()
    config = dataclasses.replace(ScenarioConfig(), calibration=str(path))
    loop = build_closed_loop(config, logs=False)
    # The model's fingertips (Drake's, on its model plant) are the calibrated ones.
    nominal = make_hand(ScenarioConfig())[0]
    x = np.r_[loop.grasp.q, np.zeros(loop.hand.nv)]
    for i, (errors, scaled) in enumerate(_finger_errors(nominal, ERRORS)):
        ours = tip_centres(nominal.parameters, i, loop.grasp.q_hand[None, 3 * i : 3 * i + 3], errors, scaled)[0]
        np.testing.assert_allclose(loop.hand.kinematics(x).contacts.p_WS[i], ours, atol=1e-12)
    # The ideal hand's encoders, read through the calibration's zero: the true angles less its offsets.
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    encoders = loop.diagram.GetSubsystemByName("encoders")
    reading = encoders.get_output_port().Eval(encoders.GetMyContextFromRoot(context))
    true = loop.plant.GetPositions(loop.plant.GetMyContextFromRoot(context))[loop.hand.hand_q]
    np.testing.assert_allclose(reading, true - np.linspace(-0.02, 0.02, 12), atol=1e-15)


@pytest.mark.parametrize(
    "text, needle",
    [("a: 1\n", "is not a calibration"), ("[1, 2]\n", "is not a calibration"), (": :\n", "not valid YAML")],
)
def test_a_malformed_calibration_is_named(tmp_path, text, needle):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=needle):
        load_calibration(path)


def test_a_calibration_for_another_object_or_with_bad_numbers_is_refused(tmp_path):
    path = _calibration(object_name="box").save(tmp_path / "box.yaml")
    with pytest.raises(ConfigError, match="another hand or object"):
        load_calibration(path, "sphere")
    bad = _calibration()
    path = dataclasses.replace(bad, joint_offset=(float("nan"),) * 12).save(tmp_path / "nan.yaml")
    with pytest.raises(ConfigError, match="joint_offset must be 12 finite numbers"):
        load_calibration(path)
    data = path.read_text().replace("model:", "model_: 1\nmodel:")
    (tmp_path / "extra.yaml").write_text(data)
    with pytest.raises(ConfigError, match="is not a calibration"):
        load_calibration(tmp_path / "extra.yaml")
    # A digest that is not this hand's (an edited SDF, another hand).
    other = dataclasses.replace(bad, model={"hand": "0" * 64, "object": bad.model["object"]}).save(tmp_path / "other.yaml")
    assert main(["simulate", "--quiet", "--calibration", str(other), "--duration", "0.01", "--out", str(tmp_path / "r")]) == 2


def test_a_calibration_of_another_shape_than_its_hand_is_a_one_line_error(tmp_path, capsys):
    """A file edited by hand: names that are not names, a joint or a link length too few for the hand."""
    good = _calibration()
    data = yaml.safe_load(good.save(tmp_path / "good.yaml").read_text())
    (tmp_path / "names.yaml").write_text(yaml.safe_dump({**data, "link_names": 3}))
    with pytest.raises(ConfigError, match="link_names must be a list of names, got 3"):
        load_calibration(tmp_path / "names.yaml")
    few_joints = dataclasses.replace(good, joint_offset=good.joint_offset[:11], joint_offset_sd=good.joint_offset_sd[:11],
                                     joint_names=good.joint_names[:11]).save(tmp_path / "joints.yaml")  # fmt: skip
    few_links = dataclasses.replace(good, link_length_error=good.link_length_error[:7], link_length_sd=good.link_length_sd[:7],
                                    link_names=good.link_names[:7]).save(tmp_path / "links.yaml")  # fmt: skip
    for path, says in ((few_joints, "has 11 joint offsets; the hand has 12 joints"), (few_links, "gives 7 errors; this hand has 8 link lengths")):
        assert main(["simulate", "--quiet", "--calibration", str(path), "--duration", "0.3", "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "\n" not in err, err


def test_bad_collect_folders_are_one_line_errors(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "none")]) == 2
    assert "collect folder not found" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path)]) == 2
    assert "holds no sensors.parquet" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="needs a camera"):
        collect(ScenarioConfig(), 1.0, 0, tmp_path / "c")
    with pytest.raises(ConfigError, match="positive number of seconds"):
        collect(resolve_scenario("realistic"), float("nan"), 0, tmp_path / "c")


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    """16 s of exploration on the miscalibrated hand (its truth files kept aside, as the test of each use says)."""
    folder = tmp_path_factory.mktemp("collect") / "hand"
    assert main(["collect", "--scenario", "miscalibrated", "--duration", "16", "--seed", "1", "--quiet", "--out", str(folder)]) == 0
    return folder


def _without_truth(collected, tmp_path):
    """A copy of the collect folder with its truth files deleted, and the truth."""
    folder = tmp_path / "hand"
    shutil.copytree(collected, folder)
    truth = json.loads((folder / TRUTH_META).read_text())
    (folder / TRUTH).unlink()
    (folder / TRUTH_META).unlink()
    return folder, truth


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="a known defect: the abduction offsets are observable only at second order at this grasp")
def test_the_most_excited_parameters_come_out_within_their_stated_uncertainty(collected, tmp_path):
    """A sphere's distance from a fingertip changes only at second order with an abduction offset when the
    finger's plane passes near the sphere's centre: the offset is known up to a reflection, which the
    camera's noise decides, and the proximal length moves with it; the fit's linearised σ says nothing
    of that. 16 s on the miscalibrated hand put finger 3's abduction offset 8.4 σ from the truth (124 mrad
    off, where the SDF's zero is 47 mrad off) and its proximal length 4.9 σ (seed 1; 5.6 σ on the offset,
    seed 2). The other fingers' proximal lengths come out within 1.8 σ."""
    folder, truth = _without_truth(collected, tmp_path)
    calibration = calibrate(folder)
    proximal = np.arange(0, 8, 2)
    got, sd = np.array(calibration.link_length_error)[proximal], np.array(calibration.link_length_sd)[proximal]
    assert np.all(np.abs(got - np.array(truth["link_length_error"])[proximal]) < 4 * sd), (got, sd)
    abduction = np.arange(0, 12, 3)
    got, sd = np.array(calibration.joint_offset)[abduction], np.array(calibration.joint_offset_sd)[abduction]
    assert np.all(np.abs(got - np.array(truth["joint_offset_rad"])[abduction]) < 4 * sd), (got, sd)


@pytest.mark.slow
def test_collect_then_calibrate_without_the_truth_fits_the_hand_to_the_cameras_noise(collected, tmp_path, capsys):
    """The truth files deleted before calibrating.

    Oracles: the residual after the fit is the camera's position noise (σ 0.5 mm: the
    sphere's distance from a fingertip sees nothing of its attitude), the SDF's is
    larger. (How near the parameters come to the hand's: the test below.)
    """
    folder, truth = _without_truth(collected, tmp_path)
    sensors = __import__("pandas").read_parquet(folder / SENSORS)
    assert not any("_desired" in c or c.startswith("p_WO_") or c.startswith("f_") for c in sensors.columns)
    calibration = calibrate(folder)
    assert comparison_table(calibration, folder) is None
    assert calibration.frames >= 1590
    sigma = resolve_scenario("miscalibrated").sensing.camera_position_noise
    residual, nominal = np.array(calibration.residual_rms_m), np.array(calibration.nominal_residual_rms_m)
    assert np.all((0.8 * sigma < residual) & (residual < 1.3 * sigma)), residual
    assert np.all(nominal > residual) and nominal.mean() > 1.5 * residual.mean(), (nominal, residual)
    # The command line writes what the library returns; --seconds takes the logs' start.
    assert main(["calibrate", str(folder), "--out", str(tmp_path / "c.yaml")]) == 0
    assert load_calibration(tmp_path / "c.yaml") == calibration
    assert "written to" in capsys.readouterr().out
    assert calibrate(folder, seconds=4.0).frames in range(395, 405)


@pytest.mark.slow
def test_sixteen_seconds_of_logs_are_refused_from_nothing_and_move_the_fine_tuned_network_towards_the_hand(collected, tmp_path, capsys):
    """From nothing, 16 s do not move the object in six directions the fit can tell from the camera's noise. Fine-tuned
    (the default), what the held-back windows confirm moves the network towards the hand, never away: its map against
    the simulated hand's own (the collect's truth, which the training never saw) is no farther than its base's
    (measured: 5.44 % → 4.54 %)."""
    from cybhand_drake.analysis.calibration import map_errors
    from cybhand_drake.config import PatternConfig
    from cybhand_drake.learning.patterns import _Kinematics

    folder, truth = _without_truth(collected, tmp_path)
    assert main(["train", "--from-logs", str(folder), "--scratch", "--quiet", "--out", str(tmp_path / "net")]) == 2
    assert "collect a longer exploration" in capsys.readouterr().err
    assert main(["train", "--from-logs", str(folder), "--data", "x.npz", "--quiet", "--out", str(tmp_path / "net")]) == 2
    assert main(["train", "--from-logs", str(folder), "--epochs", "20", "--quiet", "--out", str(tmp_path / "tuned")]) == 0
    tuned, base = load_checkpoint(tmp_path / "tuned" / "network.npz"), load_checkpoint(default_checkpoint())
    assert tuned.metadata["patterns"]["forward_map"]["mlp_steps"] == 0  # a prior's residual is a constant: no MLP
    assert tuned.metadata["fine_tuned_from"] == str(default_checkpoint().resolve())
    offset = np.array(truth["joint_offset_rad"])
    hand = dataclasses.replace(_calibration(), link_length_error=tuple(truth["link_length_error"]), joint_offset=tuple(offset))
    true_kin = _Kinematics(dataclasses.replace(resolve_scenario("miscalibrated"), calibration=str(hand.save(tmp_path / "hand.yaml"))))
    states = __import__("pandas").read_parquet(collected / TRUTH)
    joints = [c for c in states.columns if c.startswith("q_") and c.endswith(" [rad]") and "_measured" not in c]
    theta = states[joints].to_numpy()[::100]
    pose = states[["p_WO_x [m]", "p_WO_y [m]", "p_WO_z [m]", "roll [rad]", "pitch [rad]", "yaw [rad]"]].to_numpy()[::100]
    maps = {name: (lambda th, u, net=net: net.joint_maps(th + offset)) for name, net in (("base", base), ("tuned", tuned))}
    errors = map_errors(true_kin.joint_map, maps, theta, pose, PatternConfig().range_scale)
    assert 0.04 < errors["base"]["error"] < 0.07  # the base is the model's network, some 5 % off this hand
    assert errors["tuned"]["error"] <= errors["base"]["error"] + 1e-3, errors


@pytest.mark.slow
def test_a_fine_tuning_that_cannot_be_is_refused_in_one_line(collected, tmp_path, capsys):
    folder, _ = _without_truth(collected, tmp_path)
    net = str(tmp_path / "net")
    for args, says in [
        (["--base", str(default_checkpoint("three_finger"))], "was trained on hand 'three_finger'"),
        (["--scratch", "--base", str(default_checkpoint())], "--scratch learns from nothing"),
        (["--base", str(default_checkpoint()), "--calibration", "c.yaml"], "not both"),
        (["--calibration", str(dataclasses.replace(_calibration(), model=model_digest("sphere", "three_finger")).save(tmp_path / "other.yaml"))],
         "made for another"),
    ]:
        assert main(["train", "--from-logs", str(folder), *args, "--quiet", "--out", net]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "\n" not in err, err
    assert main(["train", "--scratch", "--quiet", "--out", net]) == 2
    assert "go with --from-logs" in capsys.readouterr().err


def _linear_hand_logs(collected, tmp_path, rng):
    """A collect folder whose sensors are a known linear hand's: Θ = Θ₀ + B s(t), Δu = F ΔΘ, 60 s at 100 Hz.

    Returns (folder, B (12, 6), F (6, 12)).
    """
    folder, _ = _without_truth(collected, tmp_path)
    table = __import__("pandas").read_parquet(folder / SENSORS)
    joints = [c for c in table.columns if c.startswith("q_") and c.endswith("_reading [rad]")]
    B = np.linalg.qr(rng.normal(size=(12, 6)))[0]
    F = rng.normal(size=(6, 12)) * np.r_[np.full(3, 0.03), np.full(3, 0.6)][:, None]  # ±10 mm, ±0.1 rad as explored
    t = np.arange(6000) * 0.01
    s = np.column_stack([0.05 * np.sin(2 * np.pi * t / (1.3 + 0.7 * k) + k) for k in range(6)])
    theta0 = table[joints].to_numpy()[0]
    theta = theta0 + s @ B.T
    u = np.cumsum(np.r_[np.zeros((1, 6)), np.diff(theta, axis=0) @ F.T], axis=0)  # world-frame increments F ΔΘ
    p = table[CAMERA_COLUMNS[4:7]].to_numpy()[0] + u[:, :3] + rng.normal(0, 5e-4, (len(t), 3))
    steps = Rotation.from_rotvec(np.diff(u[:, 3:], axis=0))
    attitude = [Rotation.identity()]
    for step in steps:
        attitude.append(step * attitude[-1])
    R = Rotation.from_rotvec(rng.normal(0, 1e-2, (len(t), 3))) * Rotation.concatenate(attitude)
    quat = R.as_quat()[:, [3, 0, 1, 2]]
    columns = {"t [s]": t, **dict(zip(joints, theta.T)), **dict(zip(CAMERA_COLUMNS[:4], quat.T)),
               **dict(zip(CAMERA_COLUMNS[4:7], p.T)), "camera_time [s]": t}  # fmt: skip
    __import__("pandas").DataFrame(columns).to_parquet(folder / SENSORS, index=False)
    return folder, B, F


@pytest.mark.slow
def test_a_network_from_a_known_hands_logs_maps_as_that_hand_and_names_its_logs(collected, tmp_path):
    """The logs of a linear hand (camera noise 0.5 mm, 10 mrad, 60 s): the network's N is the hand's B (F B)⁻¹.

    To 12.5 % (measured; bound 20 %): 60 s of this camera fix the forward map to its noise
    floor, but its inverse amplifies what is left. The miscalibrated hand's kinematic error
    is 3 %, which is why a network from 60 s of logs does not beat the SDF's model there.
    """
    folder, B, F = _linear_hand_logs(collected, tmp_path, np.random.default_rng(5))
    out = tmp_path / "net"
    assert main(["train", "--from-logs", str(folder), "--scratch", "--epochs", "60", "--quiet", "--out", str(out)]) == 0
    network = load_checkpoint(out / "network.npz")
    provenance = network.metadata["patterns"]
    assert provenance["logs"] == str(folder.resolve())
    floor = np.sqrt(2 / 11) * np.array([5e-4, 1e-2])  # a window's two ends, each the mean of 11 frames (0.1 s at 100 Hz)
    np.testing.assert_allclose(provenance["forward_map"]["held_out_residual_m_rad"], floor, rtol=0.15)
    assert provenance["forward_map"]["mlp_steps"] == 0  # this hand's F is one matrix: no posture dependence is fitted to the noise
    theta = __import__("pandas").read_parquet(folder / SENSORS).filter(like="_reading").to_numpy()[::1500]
    true = B @ np.linalg.inv(F @ B)
    for th in theta:
        N = network.joint_maps(th[None])[0]
        assert np.linalg.norm(N - true) < 0.2 * np.linalg.norm(true), np.linalg.norm(N - true) / np.linalg.norm(true)


def _linear_hand(rng, samples=3000, noise=0.0):
    """A linear hand's exploration: Θ = 0.3 + B s(t) in a 6-dimensional subspace B, u = F (Θ − 0.3) (+ camera noise)."""
    B = np.linalg.qr(rng.normal(size=(12, 6)))[0]
    F = rng.normal(size=(6, 12)) * np.r_[np.full(3, 0.02), np.full(3, 0.1)][:, None]
    t = np.arange(samples) * 0.01
    s = np.column_stack([0.05 * np.sin(2 * np.pi * t / (1.3 + 0.7 * k) + k) for k in range(6)])
    theta = 0.3 + s @ B.T
    u = (theta - 0.3) @ F.T
    u = u + noise * rng.normal(size=u.shape) * np.r_[np.full(3, 1e-4), np.full(3, 1e-3)]
    return t, theta, Rotation.from_rotvec(u[:, 3:]).as_matrix(), u[:, :3], B, F


@pytest.mark.slow
def test_the_forward_map_and_its_inverse_recover_a_known_linear_hand():
    """Δu = F ΔΘ with F known and ΔΘ in a 6-dimensional subspace B: the fit finds F, N = C Fᵀ(F C Fᵀ)⁻¹ inverts it inside B."""
    t, theta, R, p, B, F_true = _linear_hand(np.random.default_rng(3))  # rotations of a few hundredths of a radian: increments add to 1 %
    fit = fit_forward_map(t, theta, R, p, np.r_[np.full(3, 1e-4), np.full(3, 1e-3)])
    F = fit.forward(theta[::500])
    # F is seen only on the grasp's motions: F B is what the data fix.
    np.testing.assert_allclose(F @ B, np.broadcast_to(F_true @ B, (len(F), 6, 6)), atol=0.05 * np.abs(F_true @ B).max())
    N = fit.inverse(theta[::500])
    np.testing.assert_allclose(F @ N, np.broadcast_to(np.eye(6), (len(N), 6, 6)), atol=1e-9)
    outside = N - B @ (B.T @ N)  # the part of N's joint motions outside the grasp's subspace
    assert np.abs(outside).max() < 0.02 * np.abs(N).max()


def test_the_forward_map_fit_starts_from_its_own_seed_whatever_torch_drew_before_and_leaves_its_draws_alone():
    """Two fits of the same logs after other torch draws start their MLP from the same weights and end at the same ones,
    another seed gives other weights, and the caller's next torch draw is the one it would have been without the fit.
    (On this hand F is one matrix and the MLP is not kept; where it is, its steps start from these weights.)"""
    import torch

    t, theta, R, p, _, _ = _linear_hand(np.random.default_rng(3), samples=2000)
    sigma = np.r_[np.full(3, 1e-4), np.full(3, 1e-3)]
    weights = []
    for seed in (1, 2):
        torch.manual_seed(seed)
        weights.append([w.detach().numpy().copy() for w in fit_forward_map(t, theta, R, p, sigma, seed=5).model.parameters()])
        after = torch.rand(3)
        torch.manual_seed(seed)
        np.testing.assert_array_equal(after.numpy(), torch.rand(3).numpy())
    for a, b in zip(*weights):
        np.testing.assert_array_equal(a, b)
    torch.manual_seed(1)
    other = [w.detach().numpy() for w in fit_forward_map(t, theta, R, p, sigma, seed=6).model.parameters()]
    assert not np.array_equal(other[0], weights[0][0])  # (the seed is what sets them)


@pytest.mark.parametrize("error, bound", [(0.0, 1e-3), (0.05, 0.03), (0.15, 0.03)])
def test_a_forward_map_with_a_prior_keeps_a_right_one_and_corrects_a_wrong_one(error, bound):
    """The prior's F off by ``error`` (a random change of that relative size, which puts its N 84 % and 180 % off the
    hand's): from 30 s of the hand's data with its camera's noise, the map N comes out within ``bound`` of the hand's
    (2.1 % both, measured: the data's floor), in the prior's subspace; a right prior stays as it is."""
    rng = np.random.default_rng(3)
    t, theta, R, p, B, F_true = _linear_hand(rng, noise=1.0)
    change = rng.normal(size=F_true.shape)
    prior = F_true + error * np.linalg.norm(F_true) / np.linalg.norm(change) * change
    N_prior = B @ np.linalg.inv(prior @ B)
    def prior_map(th):
        return np.broadcast_to(N_prior, (len(th), 12, 6))

    fit = fit_forward_map(t, theta, R, p, np.r_[np.full(3, 1e-4), np.full(3, 1e-3)], prior=prior_map)
    at = theta[::500]
    N = fit.inverse(at, prior_map)
    N_true = B @ np.linalg.inv(F_true @ B)
    assert np.linalg.norm(N_prior - N_true) / np.linalg.norm(N_true) >= 0.8 * error
    errors = np.linalg.norm(N - N_true, axis=(1, 2)) / np.linalg.norm(N_true)
    assert errors.max() < bound, errors
    if error == 0.0:
        assert fit.mlp_steps == 0


def _turning_hand(rng, samples=4000, noise=1e-4):
    """A hand whose grasp subspace turns with the posture, span M(Θ) with M affine in Θ, explored by motions in it.

    Returns (Θ (samples + 1, 12) with the encoders' noise [rad], δ ↦ the map Θ ↦ an
    orthonormal basis of span M(Θ + δ) (K, 12, 6)): the prior taken at shifted readings.
    """
    M0, slopes = rng.normal(size=(12, 6)), 0.5 * rng.normal(size=(12, 12, 6))

    def basis_at(delta):
        return lambda th: np.linalg.qr(M0 + np.einsum("kj,jab->kab", th + delta, slopes))[0]

    theta = [np.zeros(12)]
    for k in range(samples):  # 6 sinusoids of the grasp's coordinates, their increments moved along the subspace
        rate = np.array([0.2 * np.cos(2 * np.pi * 0.01 * k / (1.3 + 0.7 * j) + j) for j in range(6)])
        theta.append(theta[-1] + basis_at(0.0)(theta[-1][None])[0] @ rate * 0.01)
    return np.array(theta) + noise * rng.normal(size=(samples + 1, 12)), basis_at


def test_the_prior_subspace_shift_finds_the_readings_shift_and_keeps_a_right_prior():
    """On a hand whose grasp subspace turns with the posture (encoders' noise 0.1 mrad), a prior taken at readings
    shifted by δ is found shifted back by −δ (within 5 %), and the right prior is kept as it is (no shift the
    held-back motions confirm)."""
    from cybhand_drake.learning.from_logs import subspace_shift

    rng = np.random.default_rng(4)
    theta, basis_at = _turning_hand(rng)
    span = 50
    middles, motions = (theta[span:] + theta[:-span]) / 2, theta[span:] - theta[:-span]
    rows = np.arange(0, len(motions), 5)
    learn, check = rows[rows < 0.8 * len(motions) - span], rows[rows >= 0.8 * len(motions)]
    delta = 0.05 * rng.normal(size=12)
    found = subspace_shift(basis_at(delta), middles, motions, learn, check, independent=len(check) * 5 / span)
    np.testing.assert_allclose(found, -delta, atol=0.05 * np.abs(delta).max())
    assert not np.any(subspace_shift(basis_at(0.0), middles, motions, learn, check, independent=len(check) * 5 / span))


@pytest.mark.slow
def test_a_prior_at_shifted_readings_is_corrected_by_the_forward_map_fit():
    """The turning hand seen by a camera (u = ∫ F dΘ, F constant; 0.1 mm and 1 mrad of noise) and a prior N_m that is
    the hand's own map at readings shifted by δ (N_m = Q (F Q)⁻¹, Q the subspace at Θ + δ): the fit finds the shift
    (within 10 %), and its inverse's joint motions lie in the hand's subspace to a tenth of the prior's angle from it
    (measured: 0.19° at most, against the prior's median 6.7°)."""
    rng = np.random.default_rng(6)
    theta, basis_at = _turning_hand(rng, samples=4000)
    F = rng.normal(size=(6, 12)) * np.r_[np.full(3, 0.02), np.full(3, 0.1)][:, None]
    u = np.vstack([np.zeros(6), np.cumsum(np.diff(theta, axis=0) @ F.T, axis=0)])
    u = u + rng.normal(size=u.shape) * np.r_[np.full(3, 1e-4), np.full(3, 1e-3)]
    t = np.arange(len(theta)) * 0.01
    delta = 0.05 * rng.normal(size=12)

    def map_at(delta):
        def N(th):
            Q = basis_at(delta)(th)
            return Q @ np.linalg.inv(F @ Q)
        return N

    fit = fit_forward_map(t, theta, Rotation.from_rotvec(u[:, 3:]).as_matrix(), u[:, :3], np.r_[np.full(3, 1e-4), np.full(3, 1e-3)],
                          prior=map_at(delta))  # fmt: skip
    np.testing.assert_allclose(fit.subspace_shift, -delta, atol=0.1 * np.abs(delta).max())
    at = theta[::200]

    def largest_angle(N):  # [rad] between the joint motions N commands and the hand's subspace, at each posture
        cosines = np.linalg.svd(np.swapaxes(basis_at(0.0)(at), 1, 2) @ np.linalg.qr(N)[0], compute_uv=False)
        return np.arccos(np.clip(cosines[:, -1], 0.0, 1.0))

    prior_angle, angle = largest_angle(map_at(delta)(at)), largest_angle(fit.inverse(at, map_at(delta)))
    assert np.median(prior_angle) > np.radians(5) and angle.max() < 0.1 * np.median(prior_angle)


def test_a_maps_error_and_squeeze_against_the_hands_are_their_closed_forms():
    """N = 1.1 N_h moves the object 10 % too far inside the grasp (error 10 %, squeeze 0); N_h + Q with Q outside
    N_h's range by 5 % of ‖N_h‖ squeezes by exactly that; the columns are weighed by the scale of each motion."""
    from cybhand_drake.analysis.calibration import map_errors

    rng = np.random.default_rng(2)
    N_h = rng.normal(size=(12, 6))
    basis = np.linalg.qr(np.c_[N_h, rng.normal(size=(12, 6))])[0][:, 6:]  # the joint motions outside N_h's range
    Q = basis @ rng.normal(size=(6, 6))
    theta, pose, ones = np.zeros((4, 12)), np.zeros((4, 6)), np.ones(6)
    Q *= 0.05 * np.linalg.norm(N_h) / np.linalg.norm(Q)
    maps = {"long": lambda th, u: np.broadcast_to(1.1 * N_h, (len(th), 12, 6)),
            "squeezing": lambda th, u: np.broadcast_to(N_h + Q, (len(th), 12, 6)),
            "hand": lambda th, u: np.broadcast_to(N_h, (len(th), 12, 6))}  # fmt: skip
    out = map_errors(lambda th, u: N_h, maps, theta, pose, ones)
    assert out["long"]["error"] == pytest.approx(0.1, rel=1e-12) and out["long"]["squeeze"] == pytest.approx(0.0, abs=1e-12)
    assert out["squeezing"]["error"] == pytest.approx(0.05, rel=1e-12)
    assert out["squeezing"]["squeeze"] == pytest.approx(0.05, rel=1e-9)
    assert out["hand"] == {"error": pytest.approx(0.0, abs=1e-12), "squeeze": pytest.approx(0.0, abs=1e-12)}
    # An error in one column only counts by that column's scale: ten times the scale, ten times the error.
    wrong = N_h + np.c_[0.1 * N_h[:, :1], np.zeros((12, 5))]
    for scale in (ones, np.r_[10.0, np.ones(5)]):
        got = map_errors(lambda th, u: N_h, {"c": lambda th, u: np.broadcast_to(wrong, (len(th), 12, 6))}, theta, pose, scale)
        assert got["c"]["error"] == pytest.approx(0.1 * np.linalg.norm(N_h[:, 0] * scale[0]) / np.linalg.norm(N_h * scale), rel=1e-12)


@pytest.mark.slow
def test_a_collect_longer_than_an_episode_grasps_again_with_fresh_noise_and_its_first_episode_is_the_short_collect(tmp_path):
    """Episodes of 1 s: each starts at the planned grasp, their clocks follow one another, the
    camera's noise is drawn anew, the first is exactly a 1 s collect, and no window of the forward map spans two."""
    import pandas as pd

    from cybhand_drake import calibration
    from cybhand_drake.learning.from_logs import _windows

    config = resolve_scenario("miscalibrated")
    calibration.collect(config, 1.0, 1, tmp_path / "short")
    calibration.collect(config, 2.5, 1, tmp_path / "long", episode=1.0)
    sensors, truth = (pd.read_parquet(tmp_path / "long" / name) for name in (SENSORS, TRUTH))
    record = json.loads((tmp_path / "long" / "collect.json").read_text())
    assert [e["duration_s"] for e in record["episodes"]] == [1.0, 1.0, 0.5]
    assert len({e["noise_seed"] for e in record["episodes"]}) == 3 and record["episodes"][0]["noise_seed"] == config.seed
    t = sensors["t [s]"].to_numpy()
    assert np.all(np.diff(t) > 0) and sensors["episode"].tolist() == truth["episode"].tolist()
    first = truth.groupby("episode").head(1)
    joints = [c for c in truth.columns if c.startswith("q_") and c.endswith(" [rad]") and "_measured" not in c]
    np.testing.assert_array_equal(first[joints].to_numpy(), np.broadcast_to(first[joints].to_numpy()[0], (3, len(joints))))
    np.testing.assert_allclose(first["t [s]"], [0.0, 1.0, 2.0], atol=1e-12)
    short = pd.read_parquet(tmp_path / "short" / SENSORS)
    pd.testing.assert_frame_equal(sensors[sensors["episode"] == 0].reset_index(drop=True), short)
    # At each episode's first sample the hand is in the same state; its encoders read it through other noise.
    readings = sensors.groupby("episode").head(1).filter(like="_reading [rad]").filter(regex="^q_").to_numpy()
    assert readings.shape == (3, len(joints)) and np.all(np.abs(readings[1] - readings[0]) > 0)
    assert np.std(readings[1] - readings[0]) > 0.5 * np.sqrt(2) * config.sensing.joint_angle_noise
    frames = np.arange(300) * 0.01
    episode = (frames >= 1.6).astype(int)
    starts = _windows(frames, np.zeros((300, 12)), np.broadcast_to(np.eye(3), (300, 3, 3)), np.zeros((300, 3)), episode)[3]
    assert len(starts) and np.all(episode[starts] == episode[starts + int(round(1.5 / 0.01))])
    assert len(starts) < len(_windows(frames, np.zeros((300, 12)), np.broadcast_to(np.eye(3), (300, 3, 3)), np.zeros((300, 3)), 0 * episode)[3])


def test_the_studys_noise_seeds_are_other_draws_of_the_same_hand_and_their_means_are_the_row():
    """A comparison at the scenario's own seed is the run without one; another seed is other noise; the row is their mean."""
    from cybhand_drake.analysis.calibration import _run, over_seeds

    task = ("camera lost at 1 s", "paper", "SDF (nominal)", {}, 0.8, "cybhand", "miscalibrated")
    own = resolve_scenario("miscalibrated").seed
    first, second, unseeded = _run((*task, own)), _run((*task, own + 1)), _run((*task, None))
    assert first["rms_position_error_m"] == unseeded["rms_position_error_m"]
    assert first["rms_position_error_m"] != second["rms_position_error_m"]
    row = over_seeds([first, second])
    assert row["rms_position_error_m"] == pytest.approx(0.5 * (first["rms_position_error_m"] + second["rms_position_error_m"]), rel=1e-12)
    assert row["status"] == "ok" and [s["noise_seed"] for s in row["seeds"]] == [own, own + 1]
    dropped = over_seeds([first, second | {"status": "object_dropped"}])
    assert dropped["status"] == "object_dropped (1 of 2)"
