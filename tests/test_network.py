"""The network outside torch: derivatives, the torch twin, checkpoints and their errors."""

import json
import warnings

import numpy as np
import pytest
import torch
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.systems.analysis import Simulator

from cybhand_drake.errors import ConfigError
from cybhand_drake.network import Network, feature_names, load_checkpoint
from cybhand_drake.learning.training import TorchNetwork


def _random_network(architecture, features="joint", seed=0, hidden=(9, 7)):
    """A network with random weights and non-trivial normalisation, through its torch twin."""
    rng = np.random.default_rng(seed)
    n = len(feature_names(features, 12))
    torch.manual_seed(seed)
    model = TorchNetwork(architecture, n, hidden, 12)
    bilinear = architecture == "bilinear"
    net = Network(
        features=features,
        architecture=architecture,
        layers=model.layers(),
        state_mean=rng.normal(size=n),
        state_scale=rng.uniform(0.5, 2, n),
        motion_mean=np.zeros(6) if bilinear else rng.normal(scale=1e-4, size=6),
        motion_scale=rng.uniform(1e-4, 1e-3, 6),
        output_mean=np.zeros(12) if bilinear else rng.normal(scale=1e-4, size=12),
        output_scale=np.full(12, 3e-3),
        state_low=-np.ones(n),
        state_high=np.ones(n),
        time_step=0.01,
    )
    return net, model


@pytest.mark.parametrize("architecture", ["mlp", "bilinear"])
@pytest.mark.parametrize("features", ["joint", "eq14"])
def test_joint_map_and_bias_equal_finite_differences_of_the_network(architecture, features):
    net, _ = _random_network(architecture, features)
    rng = np.random.default_rng(1)
    n = net.num_state_features
    s, s_dot, twist = rng.normal(size=n), rng.normal(size=n), rng.normal(size=6)
    N, b = net.joint_map(s, s_dot, twist)
    h = 1e-6

    def delta_theta(s_, du):
        return net.predict(s_[None], du[None])[0]

    # N = ∂ΔΘ/∂Δu at Δu = 0, column by column.
    N_fd = np.column_stack(
        [(delta_theta(s, h * e) - delta_theta(s, -h * e)) / (2 * h) for e in np.eye(6) * net.motion_scale]
    ) / net.motion_scale
    np.testing.assert_allclose(N, N_fd, rtol=1e-6, atol=1e-9 * np.abs(N).max())
    # b = d/dt N(s(t)) u̇ along ṡ.
    eps = 1e-6
    N_up = net.joint_map(s + eps * s_dot, s_dot, twist)[0]
    N_down = net.joint_map(s - eps * s_dot, s_dot, twist)[0]
    np.testing.assert_allclose(b, (N_up - N_down) @ twist / (2 * eps), rtol=1e-5, atol=1e-8 * np.abs(b).max())
    # The batched float path agrees with the one-sample path.
    np.testing.assert_allclose(net.joint_maps(s[None])[0], N, rtol=1e-12, atol=1e-15)


def test_joint_map_accepts_autodiff_with_exact_derivatives():
    net, _ = _random_network("mlp")
    rng = np.random.default_rng(2)
    s, s_dot, twist = rng.normal(size=12), rng.normal(size=12), rng.normal(size=6)
    s_ad = InitializeAutoDiff(s)[:, 0]
    N_ad, b_ad = net.joint_map(s_ad, s_dot, twist)
    N, b = net.joint_map(s, s_dot, twist)
    np.testing.assert_allclose(ExtractValue(N_ad.reshape(-1))[:, 0], N.reshape(-1), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ExtractValue(b_ad)[:, 0], b, rtol=1e-12, atol=1e-15)
    # ∂b/∂s_3 against central differences.
    h = 1e-6
    e = np.eye(12)[3]
    fd = (net.joint_map(s + h * e, s_dot, twist)[1] - net.joint_map(s - h * e, s_dot, twist)[1]) / (2 * h)
    np.testing.assert_allclose(ExtractGradient(b_ad)[:, 3], fd, rtol=1e-5, atol=1e-8 * np.abs(fd).max())


@pytest.mark.parametrize("architecture", ["mlp", "bilinear"])
def test_numpy_forward_pass_equals_torch(architecture):
    net, model = _random_network(architecture, seed=3)
    rng = np.random.default_rng(3)
    s, du = rng.normal(size=(50, 12)), rng.normal(scale=5e-4, size=(50, 6))
    zs = torch.tensor((s - net.state_mean) / net.state_scale)
    zm = torch.tensor((du - net.motion_mean) / net.motion_scale)
    with torch.no_grad():
        expected = net.output_mean + net.output_scale * model.double()(zs, zm).numpy()
    np.testing.assert_allclose(net.predict(s, du), expected, rtol=1e-12, atol=1e-18)


def test_checkpoint_round_trips(tmp_path):
    net, _ = _random_network("bilinear", "eq14")
    net.metadata = {"note": "round trip", "history": [{"epoch": 1}]}
    loaded = load_checkpoint(net.save(tmp_path / "n.npz"))
    rng = np.random.default_rng(4)
    s, du = rng.normal(size=(5, 18)), rng.normal(scale=1e-3, size=(5, 6))
    np.testing.assert_array_equal(loaded.predict(s, du), net.predict(s, du))
    assert (loaded.features, loaded.architecture, loaded.time_step) == ("eq14", "bilinear", 0.01)
    assert loaded.metadata == net.metadata


def _rewrite(path, out, **changes):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    np.savez(out, **arrays)
    return out


def test_bad_checkpoints_are_refused_with_a_clear_message(tmp_path):
    net, _ = _random_network("mlp")
    good = net.save(tmp_path / "good.npz")
    with pytest.raises(ConfigError, match="checkpoint not found"):
        load_checkpoint(tmp_path / "missing.npz")
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ConfigError, match="not a readable network checkpoint"):
        load_checkpoint(corrupt)
    with pytest.raises(ConfigError, match="layer 0 has weights"):
        load_checkpoint(_rewrite(good, tmp_path / "shape.npz", W0=np.zeros((9, 20))))
    with pytest.raises(ConfigError, match="state_mean has shape"):
        load_checkpoint(_rewrite(good, tmp_path / "norm.npz", state_mean=np.zeros(18)))
    with np.load(good) as data:
        header = json.loads(str(data["header"]))
    # The same weights declared for the 24-input feature set no longer fit.
    other = _rewrite(good, tmp_path / "features.npz", header=np.array(json.dumps(header | {"features": "eq14"})))
    with pytest.raises(ConfigError, match="feature set 'eq14'"):
        load_checkpoint(other)
    unknown = _rewrite(good, tmp_path / "unknown.npz", header=np.array(json.dumps(header | {"features": "pixels"})))
    with pytest.raises(ConfigError, match="unknown feature set 'pixels'"):
        load_checkpoint(unknown)
    with pytest.raises(ConfigError, match="non-finite"):
        load_checkpoint(_rewrite(good, tmp_path / "nan.npz", c1=np.full(7, np.nan)))
    with pytest.raises(ConfigError, match="motion_scale must be positive, got 0"):
        load_checkpoint(_rewrite(good, tmp_path / "scale.npz", motion_scale=np.r_[np.ones(5), 0.0]))


def test_mapper_system_outputs_the_networks_map_and_warns_out_of_range(loop):
    from cybhand_drake.systems.neural import NeuralMapper, OutOfDistributionWarning

    net, _ = _random_network("mlp", hidden=(8,))
    hand = loop.hand
    x = loop.initial_state()
    x[hand.nq + hand.hand_v] = np.linspace(-0.1, 0.1, 12)
    x[hand.nq + hand.object_linear_v] = [0.01, 0.0, -0.02]
    net.state_low, net.state_high = x[hand.hand_q] - 0.05, x[hand.hand_q] + 0.05
    mapper = NeuralMapper(hand, net)
    context = mapper.CreateDefaultContext()
    mapper.GetInputPort("plant_state").FixValue(context, x)
    N, b = net.joint_map(x[hand.hand_q], x[hand.nq + hand.hand_v], hand.object_twist(x))
    np.testing.assert_array_equal(mapper.GetOutputPort("joint_motion").Eval(context), np.r_[N.reshape(-1), b])
    far = x.copy()
    far[hand.hand_q[4]] += 0.2
    mapper.GetInputPort("plant_state").FixValue(context, far)
    with pytest.warns(OutOfDistributionWarning, match=r"theta_22.*outside its training range"):
        mapper.GetOutputPort("joint_motion").Eval(context)
    # Once per simulation: a new state in the same run is quiet, a new run warns again.
    further = far.copy()
    further[hand.hand_q[4]] += 0.01
    mapper.GetInputPort("plant_state").FixValue(context, further)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OutOfDistributionWarning)
        mapper.GetOutputPort("joint_motion").Eval(context)
    Simulator(mapper, context).Initialize()
    mapper.GetInputPort("plant_state").FixValue(context, far)
    with pytest.warns(OutOfDistributionWarning, match="theta_22"):
        mapper.GetOutputPort("joint_motion").Eval(context)
    # The AutoDiffXd copy carries the same network.
    mapper_ad = mapper.ToAutoDiffXd()
    context_ad = mapper_ad.CreateDefaultContext()
    mapper_ad.GetInputPort("plant_state").FixValue(context_ad, InitializeAutoDiff(x)[:, 0])
    value = ExtractValue(mapper_ad.GetOutputPort("joint_motion").Eval(context_ad))[:72, 0]
    np.testing.assert_allclose(value, N.reshape(-1), rtol=1e-12, atol=1e-15)


def test_a_checkpoint_for_another_grasp_warns(tmp_path):
    from cybhand_drake.config import GraspConfig
    from cybhand_drake.systems.neural import OutOfDistributionWarning, default_checkpoint, load_mapper_network

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the shipped one, for the default grasp: no warning
        load_mapper_network(None, GraspConfig())
    with pytest.warns(OutOfDistributionWarning, match="another grasp"):
        load_mapper_network(default_checkpoint(), GraspConfig(squeeze_force=3.0))
