"""The neural inverse-Jacobian mapper: a trained network in place of κ_h⁻¹ in Eq. 11.

Same ports as :class:`cybhand_drake.systems.mapper.AnalyticMapper` (input
``plant_state``; output ``joint_motion``: N (6n, row-major n × 6), then b (n,)). The network is evaluated from its own
weights, compiled by numba in float and by numpy on AutoDiffXd (the same text), so
the system converts to AutoDiffXd and the closed loop linearises through it.

It needs no contact geometry and no Drake kinematics: the state features come
straight from the state (:mod:`cybhand_drake.network`).
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.config import GraspConfig, ScenarioConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.hand import HandModel
from cybhand_drake.hands import DEFAULT_HAND
from cybhand_drake.kernels import network_features
from cybhand_drake.models import model_digest
from cybhand_drake.network import Network, load_checkpoint
from cybhand_drake.scalar import SCALARS, values_of
from cybhand_drake.systems.mapper import declare_mapper_ports

__all__ = ["NeuralMapper", "NeuralMapper_", "OutOfDistributionWarning", "default_checkpoint", "load_mapper_network"]


class OutOfDistributionWarning(UserWarning):
    """The network is asked about configurations unlike its training patterns."""


#: Grasp keys a checkpoint's grasp is not compared on: the reach check's threshold says
#: which postures are refused, and the squeeze law how hard the fingers press, not where
#: they hold the object.
UNCOMPARED_GRASP_KEYS = ("singular_sigma", "squeeze")


def default_checkpoint(hand: str = DEFAULT_HAND) -> Path:
    """The checkpoint shipped with the package for a shipped hand (see ``cybhand_drake/data/README.md``).

    The default hand's is ``data/network.npz``, another shipped hand's
    ``data/hands/NAME/network.npz``; a hand that has none (a description of one's own)
    gets the default hand's, which it then refuses.
    """
    data = Path(__file__).resolve().parent.parent / "data"
    own = data / "hands" / str(hand) / "network.npz"
    return own if hand != DEFAULT_HAND and own.is_file() else data / "network.npz"


def load_mapper_network(path: str | Path | None, grasp: GraspConfig) -> Network:
    """Load a checkpoint for a scenario's hand and grasp, or fail clearly.

    Args:
        path: the checkpoint; None for the one shipped for the grasp's hand (:func:`default_checkpoint`).
        grasp: the scenario's grasp (object, its position, contact placement, squeeze).

    Raises:
        ConfigError: unreadable checkpoint, or trained on another hand model.

    Warns:
        OutOfDistributionWarning: trained with another object or another grasp.
    """
    path = Path(path) if path is not None else default_checkpoint(grasp.hand)
    network = _checkpoint(path)
    provenance = network.metadata.get("patterns") or {}
    trained = provenance.get("model_digest") or {} if isinstance(provenance, dict) else None
    scenario = provenance.get("scenario") or {} if isinstance(provenance, dict) else None
    if not isinstance(trained, dict) or not isinstance(scenario, dict):
        raise ConfigError(f"{path}: its metadata on the training patterns is malformed")
    object_name = grasp.object
    digest = model_digest(object_name, grasp.hand)
    if trained.get("hand") not in (None, digest["hand"]):
        trained_hand = (scenario.get("grasp") or {}).get("hand", "cybhand")
        other = f"hand {trained_hand!r}" if trained_hand != grasp.hand else "another version of its model files"
        raise ConfigError(f"{path} was trained on {other}, not on hand {grasp.hand!r}; train one with cybhand train --hand {grasp.hand}")
    if trained.get("object") not in (None, digest["object"]):
        warnings.warn(
            f"{path} was trained with another object than {object_name!r}; its map is probably wrong here",
            OutOfDistributionWarning,
            stacklevel=2,
        )
    trained_grasp = _compared(scenario.get("grasp"))
    if trained_grasp is not None and trained_grasp != _compared(ScenarioConfig(grasp=grasp).to_dict()["grasp"]):
        warnings.warn(
            f"{path} was trained for another grasp ({trained_grasp}); its map is an extrapolation here",
            OutOfDistributionWarning,
            stacklevel=2,
        )
    return network


def _compared(grasp):
    """A recorded grasp without :data:`UNCOMPARED_GRASP_KEYS` (anything but a mapping as it is)."""
    return {k: v for k, v in grasp.items() if k not in UNCOMPARED_GRASP_KEYS} if isinstance(grasp, dict) else grasp


def _checkpoint(path: Path) -> Network:
    """:func:`load_checkpoint`, read once per file version in a process (a study's worker builds many loops)."""
    try:
        stat = path.stat()
    except OSError:
        return load_checkpoint(path)  # its own one-line error for a missing file
    return _read_checkpoint(str(path.resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=8)
def _read_checkpoint(path: str, mtime_ns: int, size: int) -> Network:
    return load_checkpoint(path)


@TemplateSystem.define("NeuralMapper_", T_list=SCALARS)
def NeuralMapper_(T):
    class Impl(LeafSystem_[T]):
        """N and b from a trained network.

        Args:
            hand: a float HandModel (for the state layout).
            network: the trained network; in float the mapper compiles a copy of its
                weights when it is made (a later change to ``network`` reaches the
                AutoDiffXd copies only).
        """

        def _construct(self, hand: HandModel, network: Network, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if network.joints != hand.n:
                raise ConfigError(f"the network maps to {network.joints} joints; hand {hand.description.name!r} has {hand.n}")
            self._hand = hand
            self._network = network
            self._warned = False  # once per simulation: Simulator.Initialize() clears it
            self.DeclareInitializationPublishEvent(self._rearm_warning)
            if T is float:  # features, network and range check in one compiled call, on the weights taken now
                self._motion = network.compiled_mapper_motion()
            self._state_port = declare_mapper_ports(self, T, hand, self._calc_motion)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._hand, other._network, converter=converter)

        def _rearm_warning(self, context):
            self._warned = False
            return EventStatus.Succeeded()

        @property
        def network(self) -> Network:
            return self._network

        def state_features(self, x):
            """(s, ṡ, u̇) of the network at plant state x (any scalar): :func:`~cybhand_drake.kernels.network_features`."""
            net = self._network
            return network_features.py_func(x, net.features == "joint", net.time_step)

        def _calc_motion(self, context, x):
            if T is float:
                motion, outside = self._motion(x)
                if outside and not self._warned:
                    self._warn(context, self.state_features(x)[0])
                return motion
            s, s_dot, twist = self.state_features(x)
            if not self._warned:
                self._warn(context, values_of(s))
            N, b = self._network.joint_map(s, s_dot, twist)
            return np.concatenate([N.reshape(-1), b])

        def _warn(self, context, s) -> None:
            """Warn, once per simulation, if the state features s (float) are outside the training range."""
            outside = self._network.out_of_range(s)
            if outside:
                self._warned = True
                warnings.warn(
                    f"at t = {values_of(context.get_time()):.3f} s "
                    f"the network's inputs {outside[:4]}{'…' if len(outside) > 4 else ''} are outside its "
                    "training range; its inverse Jacobian is an extrapolation",
                    OutOfDistributionWarning,
                    stacklevel=3,
                )

    return Impl


NeuralMapper = NeuralMapper_[None]
