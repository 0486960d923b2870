"""The neural inverse Jacobian: feature sets, the network outside torch, and its checkpoint file.

The network maps object motion to joint motion in place of κ_h⁻¹Gᵀ. Its inputs are
*state features* s, which say where the hand is, and the object displacement Δu
(see :mod:`cybhand_drake.learning.patterns` for the quantities):

- ``"joint"`` (18 inputs): s = Θ. The rigid-contact kinematics ΔΘ = κ_h⁻¹(Θ)Gᵀ Δu
  depend on the joint angles and Δu alone (the object pose follows from Θ through
  the contacts), so these inputs carry exactly what the map needs. This is the
  paper's input count (section 6: "18 inputs characterizing the object Cartesian
  position and hand joint positions").
- ``"eq14"`` (24 inputs): s = (u, ΔΘ_{k−1}), the variables of the paper's Eq. 14.
  The pose u fixes Θ only for one grasp and no rolling, and ΔΘ_{k−1} lets a network
  predict ΔΘ_k ≈ ΔΘ_{k−1} without learning the Jacobian at all; it is kept for
  comparison.

Two architectures (tanh hidden layers, linear output):

- ``"mlp"``: ΔΘ = f(s, Δu), the paper's network; N = ∂f/∂Δu at Δu = 0.
- ``"bilinear"``: ΔΘ = g(s) Δu with g a network of 72 outputs, which builds in that
  the map is linear in Δu; N = g(s) exactly.

Either way the mapper needs N(x) and the bias b = Ṅ u̇ = (∂N/∂s ṡ) u̇ (so that
Θ̈ = N ü + b when Θ̇ = N u̇); :meth:`Network.joint_map` computes both with forward-mode
derivatives of the network, for float or AutoDiffXd inputs: the per-sample code is
compiled by numba for float and run as plain Python on AutoDiffXd object arrays.

Inputs and outputs are normalised with statistics fitted on the training patterns
and stored with the weights in a ``.npz`` checkpoint (no pickled objects).
"""

from __future__ import annotations

import types
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from cybhand_drake.errors import ConfigError, shown
from cybhand_drake.kernels import network_features
from cybhand_drake.npz import read_npz, write_npz

__all__ = ["Network", "load_checkpoint", "state_features", "feature_names", "joint_names", "FEATURE_SETS", "FORMAT", "NORMALISATION"]

#: The checkpoint format this module writes and reads (a checkpoint records it; another is refused).
FORMAT = "cybhand-network/1"
#: The feature sets a network reads its state from.
FEATURE_SETS = ("joint", "eq14")


def joint_names(n: int, per_finger: int | tuple[int, ...] = 3) -> list[str]:
    """Names of a hand's n joint angles as features: theta_<finger><joint>, both from 1.

    ``per_finger``: the joints of every finger, or of each (J_i, summing to n).
    """
    counts = per_finger if isinstance(per_finger, tuple) else (per_finger,) * -(-n // per_finger)
    return [f"theta_{i + 1}{j + 1}" for i, count in enumerate(counts) for j in range(count)][:n]


def feature_names(features: str, n: int, per_finger: int | tuple[int, ...] = 3) -> list[str]:
    """Names of the state features of a feature set for a hand of n joints, ``per_finger`` as :func:`joint_names` (the order of s)."""
    if features == "joint":
        return joint_names(n, per_finger)
    return ["x", "y", "z", "roll", "pitch", "yaw"] + [f"d{name}_prev" for name in joint_names(n, per_finger)]
#: A state feature further than this share of its training span outside the span is out of distribution.
RANGE_MARGIN = 0.1
#: The most layers a checkpoint may declare.
MAX_LAYERS = 64


def state_features(features: str, arrays: dict) -> np.ndarray:
    """State features s (P, n) of a set of patterns (the arrays of a PatternSet)."""
    if features == "joint":
        return arrays["theta"]
    return np.concatenate([arrays["u"], arrays["dtheta_prev"]], axis=1)


@njit(cache=True)
def _jet(layers, z, V, a, b, second):
    """A tanh network's value f(z), derivatives f'(z)·V (columns), and f''(z)[a, b] if ``second``.

    Compiled for float; :data:`_joint_map_python` runs the same code on AutoDiffXd
    object arrays. Without ``second`` the last value returned is zero.
    """
    h, hV, ha, hb, hab = z, V, a, b, np.zeros_like(a)
    for i in range(len(layers) - 1):
        W, c = layers[i]
        s = W @ h + c
        t = np.tanh(s)
        d1 = 1 - t * t
        if second:
            sa, sb, sab = W @ ha, W @ hb, W @ hab
            ha, hb, hab = d1 * sa, d1 * sb, -2 * t * d1 * sa * sb + d1 * sab
        h, hV = t, np.expand_dims(d1, 1) * (W @ hV)
    W, c = layers[-1]
    return W @ h + c, W @ hV, (W @ hab if second else np.zeros_like(c))


@njit(cache=True)
def _joint_map(layers, bilinear, s, s_dot, twist, state_mean, state_scale, motion_mean, motion_scale, output_scale):
    """N (n, 6) and b (n,) at state features s with rate s_dot, n joints (see :meth:`Network.joint_map`).

    Compiled for float; :data:`_joint_map_python` is the same text for AutoDiffXd.
    """
    zs = (s - state_mean) / state_scale
    zs_dot = s_dot / state_scale
    n = len(zs)
    if bilinear:
        none = np.zeros_like(zs)
        g, g_dot, _ = _jet(layers, zs, np.expand_dims(zs_dot, 1), none, none, False)
        scale = np.expand_dims(output_scale, 1) / np.expand_dims(motion_scale, 0)
        joints = len(output_scale)
        return scale * g.reshape(joints, 6), (scale * g_dot.reshape(joints, 6)) @ twist
    V = np.zeros((n + 6, 6))
    for k in range(6):
        V[n + k, k] = 1.0 / motion_scale[k]
    z = np.concatenate((zs, -motion_mean / motion_scale))
    a = np.concatenate((np.zeros_like(zs), twist / motion_scale))
    b = np.concatenate((zs_dot, np.zeros_like(twist)))
    _, J, H = _jet(layers, z, V, a, b, True)
    return np.expand_dims(output_scale, 1) * J, output_scale * H


def _python_twin(compiled, **callees):
    """The Python function behind a compiled one, its compiled callees replaced (for object arrays)."""
    f = compiled.py_func
    return types.FunctionType(f.__code__, {**f.__globals__, **callees}, f.__name__, f.__defaults__, f.__closure__)


#: :func:`_joint_map` on AutoDiffXd object arrays: the same text, calling the Python ``_jet``.
#: Every compiled function it calls must be rebound here (the AutoDiffXd test in
#: tests/test_network.py fails otherwise).
_joint_map_python = _python_twin(_joint_map, _jet=_jet.py_func)


@njit(cache=True)
def _any_outside(s, low, high):
    """Whether any s[i] lies outside [low[i], high[i]] (float)."""
    for i in range(len(s)):
        if s[i] < low[i] or s[i] > high[i]:
            return True
    return False


@njit(cache=True)
def _mapper_motion(x, joint, time_step, layers, bilinear, state_mean, state_scale, motion_mean, motion_scale, output_scale,
                   low, high):  # fmt: skip
    """(joint_motion (7n,): N row-major then b, whether a state feature is outside [low, high]) at plant state x."""
    s, s_dot, twist = network_features(x, joint, time_step)
    N, b = _joint_map(layers, bilinear, s, s_dot, twist, state_mean, state_scale, motion_mean, motion_scale, output_scale)
    n = len(b)
    out = np.empty(7 * n)
    for i in range(n):
        for j in range(6):
            out[6 * i + j] = N[i, j]
        out[6 * n + i] = b[i]
    return out, _any_outside(s, low, high)


@dataclass
class Network:
    """A trained inverse-Jacobian network (see the module docstring).

    Attributes:
        features: "joint" or "eq14"; architecture: "mlp" or "bilinear".
        layers: [(W (n_out, n_in), c (n_out,))], in normalised units.
        state_mean, state_scale: normalisation of s [its units].
        motion_mean, motion_scale: normalisation of Δu [m, rad] (mean 0 for "bilinear").
        output_mean, output_scale: normalisation of ΔΘ [rad] (mean 0 for "bilinear").
        state_low, state_high: the range of s over the training patterns.
        time_step: Δt of the training patterns [s] (ΔΘ_{k−1} ≈ Θ̇ Δt for "eq14").
        metadata: how it was trained, on what, and how well it did.
    """

    features: str
    architecture: str
    layers: list
    state_mean: np.ndarray
    state_scale: np.ndarray
    motion_mean: np.ndarray
    motion_scale: np.ndarray
    output_mean: np.ndarray
    output_scale: np.ndarray
    state_low: np.ndarray
    state_high: np.ndarray
    time_step: float
    metadata: dict = field(default_factory=dict)

    @property
    def joints(self) -> int:
        """n, the joints of the hand it maps to."""
        return len(self.output_scale)

    @property
    def joints_per_finger(self) -> int | tuple[int, ...]:
        """Each finger's joints, as its patterns record them; else J, from the hand they record (three when they record none, or it cannot be read)."""
        from cybhand_drake.errors import ModelError
        from cybhand_drake.hands import load_hand

        counts = (self.metadata.get("patterns") or {}).get("joint_counts") if isinstance(self.metadata.get("patterns"), dict) else None
        if isinstance(counts, list) and counts and all(isinstance(c, int) for c in counts) and sum(counts) == self.joints:
            return tuple(counts)
        recorded = self.metadata
        for key in ("patterns", "scenario", "grasp"):
            recorded = recorded.get(key) if isinstance(recorded, dict) else None
        hand = recorded.get("hand", "cybhand") if isinstance(recorded, dict) else "cybhand"
        try:
            fingers = len(load_hand(hand).fingers) if isinstance(hand, str) else 0
        except ModelError:
            return 3
        if not fingers:
            return 3
        return self.joints // fingers if self.joints % fingers == 0 else 3

    @property
    def num_state_features(self) -> int:
        return len(feature_names(self.features, self.joints))

    # -- batched float evaluation ------------------------------------------------------
    def predict(self, s: np.ndarray, du: np.ndarray) -> np.ndarray:
        """ΔΘ (P, n) [rad] for state features s (P, ·) and displacements Δu (P, 6)."""
        zs = (s - self.state_mean) / self.state_scale
        zm = (du - self.motion_mean) / self.motion_scale
        if self.architecture == "mlp":
            out = self._forward(np.concatenate([zs, zm], axis=1))
            return self.output_mean + self.output_scale * out
        g = self._forward(zs).reshape(-1, self.joints, 6)
        return self.output_scale * np.einsum("pij,pj->pi", g, zm)

    @property
    def map_relative_error(self) -> float | None:
        """How far its forward map is from the hand's, per unit of motion, as its fit on held-out windows of logs measured it [-].

        The part of the windows' position residual the camera's noise does not explain,
        √(r² − σ²), over their RMS motion (:mod:`cybhand_drake.learning.from_logs`'s
        ``forward_map`` record). None for a network not learned from logs: its error
        against a hand is not measured. (On `miscalibrated`, 240 s: 1.4 % for the
        fine-tuned network, 3.1 % for the SDF's model, whose links are 3 % off.)
        """
        record = (self.metadata.get("patterns") or {}).get("forward_map") if isinstance(self.metadata.get("patterns"), dict) else None
        if not isinstance(record, dict) or "held_out_motion_m_rad" not in record:
            return None
        residual, floor, motion = (float(record[k][0]) for k in ("held_out_residual_m_rad", "camera_sigma_m_rad", "held_out_motion_m_rad"))
        return float(np.sqrt(max(0.0, residual**2 - floor**2)) / motion) if motion > 0 else None

    def joint_maps(self, s: np.ndarray) -> np.ndarray:
        """N (P, n, 6) at state features s (P, ·), batched, float."""
        if self.architecture == "bilinear":
            g = self._forward((s - self.state_mean) / self.state_scale).reshape(-1, self.joints, 6)
            return self.output_scale[:, None] * g / self.motion_scale
        # ∂f/∂Δu at Δu = 0 by forward-mode derivatives, sample by sample (N of joint_map).
        rest = np.zeros(s.shape[1]), np.zeros(6)
        return np.array([self.joint_map(si, *rest)[0] for si in s])

    def _forward(self, z: np.ndarray) -> np.ndarray:
        for i, (W, c) in enumerate(self.layers):
            z = z @ W.T + c
            if i < len(self.layers) - 1:
                z = np.tanh(z)
        return z

    # -- one sample, any scalar ----------------------------------------------------------
    def joint_map(self, s: np.ndarray, s_dot: np.ndarray, twist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """N (n, 6) and bias b = (∂N/∂s ṡ) u̇ (n,) at one state; any scalar type.

        Args:
            s: state features.
            s_dot: their time derivative [units/s].
            twist: the object twist u̇ = (v_WO, ω_WO) (6,) [m/s, rad/s].
        """
        args = (s, s_dot, twist, self.state_mean, self.state_scale, self.motion_mean, self.motion_scale, self.output_scale)
        if s.dtype == object or s_dot.dtype == object or twist.dtype == object:
            return _joint_map_python(tuple(self.layers), self.architecture == "bilinear", *args)
        layers = tuple((np.ascontiguousarray(W, float), np.ascontiguousarray(c, float)) for W, c in self.layers)
        return _joint_map(layers, self.architecture == "bilinear", *args)

    def compiled_mapper_motion(self):
        """x ↦ (N row-major then b (7n,), whether a state feature is outside the training range with the margin).

        Float, compiled, from the plant state x (:func:`cybhand_drake.kernels.network_features`),
        on a copy of the weights, normalisation and range taken now: for a hot path (the
        neural mapper's step), where :meth:`joint_map` reads the weights at every call.
        """
        layers = tuple((np.array(W, float, order="C"), np.array(c, float, order="C")) for W, c in self.layers)
        norm = tuple(np.array(v, float) for v in (self.state_mean, self.state_scale, self.motion_mean, self.motion_scale,
                                                   self.output_scale))  # fmt: skip
        margin = RANGE_MARGIN * (self.state_high - self.state_low)
        low, high = np.array(self.state_low - margin, float), np.array(self.state_high + margin, float)
        joint, time_step, bilinear = self.features == "joint", float(self.time_step), self.architecture == "bilinear"
        return lambda x: _mapper_motion(x, joint, time_step, layers, bilinear, *norm, low, high)

    def out_of_range(self, s) -> list[str]:
        """Names of the state features in s (n,) outside the training range (with a margin)."""
        margin = RANGE_MARGIN * (self.state_high - self.state_low)
        bad = (s < self.state_low - margin) | (s > self.state_high + margin)
        if not np.count_nonzero(bad):  # (ndarray.any goes through a Python function: this runs every step)
            return []
        return [name for name, b in zip(feature_names(self.features, self.joints, self.joints_per_finger), bad) if b]

    # -- files ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the checkpoint (weights, normalisation, features, architecture, metadata)."""
        arrays = {f"W{i}": W for i, (W, _) in enumerate(self.layers)} | {f"c{i}": c for i, (_, c) in enumerate(self.layers)}
        arrays |= {name: getattr(self, name) for name in NORMALISATION}
        header = {
            "format": FORMAT,
            "features": self.features,
            "architecture": self.architecture,
            "num_layers": len(self.layers),
            "time_step": self.time_step,
            "metadata": self.metadata,
        }
        return write_npz(path, header, arrays)


#: The normalisation vectors of a :class:`Network` (its inputs' and outputs' means and scales, and its inputs' range).
NORMALISATION = ("state_mean", "state_scale", "motion_mean", "motion_scale", "output_mean", "output_scale", "state_low", "state_high")


def load_checkpoint(path: str | Path) -> Network:
    """Read and check a checkpoint written by :meth:`Network.save`.

    Raises:
        ConfigError: the file is missing or corrupted, or holds a network of an unknown
            feature set or architecture or of inconsistent shapes.
    """
    header, arrays = read_npz(path, "network checkpoint", FORMAT)
    arrays = {k: v.astype(float) for k, v in arrays.items()}
    features, architecture = header.get("features"), header.get("architecture")
    if not isinstance(features, str) or features not in FEATURE_SETS:
        raise ConfigError(f"{path}: unknown feature set {shown(features)}; expected one of {sorted(FEATURE_SETS)}")
    if architecture not in ("mlp", "bilinear"):
        raise ConfigError(f"{path}: unknown architecture {shown(architecture)}")
    num_layers, time_step, metadata = header.get("num_layers"), header.get("time_step", 0.0), header.get("metadata", {})
    if not isinstance(num_layers, int) or isinstance(num_layers, bool) or not 1 <= num_layers <= MAX_LAYERS:
        raise ConfigError(f"{path}: num_layers must be a whole number in [1, {MAX_LAYERS}], got {shown(num_layers)}")
    if not isinstance(time_step, (int, float)) or isinstance(time_step, bool) or not 0 <= time_step < float("inf"):
        raise ConfigError(f"{path}: time_step must be a number ≥ 0 [s], got {shown(time_step)}")
    if not isinstance(metadata, dict):
        raise ConfigError(f"{path}: metadata must be a mapping, got {shown(metadata)}")
    try:
        layers = [(arrays[f"W{i}"], arrays[f"c{i}"]) for i in range(num_layers)]
        vectors = {name: arrays[name] for name in NORMALISATION}
    except KeyError as err:
        raise ConfigError(f"{path}: missing array {err}") from None
    joints = vectors["output_scale"].shape[0] if vectors["output_scale"].ndim == 1 else 0
    if not 6 <= joints <= 3 * 64:
        raise ConfigError(f"{path}: output_scale has shape {vectors['output_scale'].shape}, expected (n,) for a hand of n joints")
    n = len(feature_names(features, joints))
    inputs, outputs = (n + 6, joints) if architecture == "mlp" else (n, 6 * joints)
    expected = {"state": n, "motion": 6, "output": joints}
    for name, value in vectors.items():
        size = expected[name.split("_")[0]]
        if value.shape != (size,):
            raise ConfigError(f"{path}: {name} has shape {value.shape}, expected ({size},) for feature set {features!r}")
    width = inputs
    for i, (W, c) in enumerate(layers):
        if W.ndim != 2 or W.shape[1] != width or c.shape != (W.shape[0],):
            raise ConfigError(
                f"{path}: layer {i} has weights {W.shape} and bias {c.shape}, expected {width} inputs "
                f"for a {architecture} network on feature set {features!r}"
            )
        width = W.shape[0]
    if not layers or width != outputs:
        raise ConfigError(f"{path}: the network has {width} outputs, a {architecture} network needs {outputs}")
    if not all(np.all(np.isfinite(v)) for v in arrays.values()):
        raise ConfigError(f"{path}: non-finite weights or normalisation")
    for name in ("state_scale", "motion_scale", "output_scale"):
        if np.any(vectors[name] <= 0):
            raise ConfigError(f"{path}: {name} must be positive, got {vectors[name].min():g}")
    return Network(
        features=features,
        architecture=architecture,
        layers=layers,
        time_step=float(time_step),
        metadata=metadata,
        **vectors,
    )
