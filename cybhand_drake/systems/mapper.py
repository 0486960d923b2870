"""Inverse-Jacobian mappers: object motion to joint motion, the role of κ_h⁻¹ in Eq. 11.

Every mapper has the same ports, so one replaces another in the diagram:

- input ``plant_state`` x = (q, v) of the plant (hand and object);
- output ``joint_motion`` (7n,) for a hand of n joints: first N(x), (n, 6) row-major,
  the joint rates that carry the object with twist u̇ while the fingertips roll without
  slipping, Θ̇_h = N u̇ (analytically N = κ_h⁻¹ Gᵀ, Eq. 4) [rad/m, rad/rad]; then b(x), (n,),
  the joint acceleration at zero object acceleration, so that Θ̈_h = N ü + b
  [rad/s²]. :func:`split_joint_motion` takes it apart.

One port rather than two: the framework's call into a Python output is most of what
a step of the compiled mapper costs. The output depends on the state only, never on
the controller's command, so the controller can apply N to its commanded object
acceleration without an algebraic loop.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector_, Context, InputPort, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from cybhand_drake.errors import ConfigError
from cybhand_drake.grasp_math import dls_damping, skew, solve
from cybhand_drake.hand import GraspKinematics, HandModel
from cybhand_drake.kernels import mapper_motion
from cybhand_drake.scalar import SCALARS, as_scalar, values_of

__all__ = [
    "AnalyticMapper",
    "AnalyticMapper_",
    "Redundancy",
    "analytic_joint_motion",
    "declare_mapper_ports",
    "joint_motion",
    "joint_motion_size",
    "split_joint_motion",
]


def joint_motion_size(n: int) -> int:
    """Size of the ``joint_motion`` port of a hand of n joints: N (n × 6, row-major), then b (n)."""
    return 7 * n


def split_joint_motion(stacked):
    """(N (n, 6), b (n,)) of a ``joint_motion`` value (7n,)."""
    n = len(stacked) // 7
    return stacked[: 6 * n].reshape(n, 6), stacked[6 * n :]


def joint_motion_slots(hand: HandModel, stacked, padded: bool):
    """A ``joint_motion`` value (7n,) in the hand's joint slots (7FJ,) (``padded``), or back (the padding's rows dropped).

    The identity for a hand of even fingers (:meth:`~cybhand_drake.hand.HandModel.padded`).
    """
    if hand.even:
        return stacked
    N, b = split_joint_motion(stacked)
    convert = hand.padded if padded else hand.unpadded
    return np.concatenate([np.ravel(convert(N)), convert(b)])


def analytic_joint_motion(
    hand: HandModel, context: Context, x: np.ndarray, damping: tuple[float, float] | None = None,
    redundancy: "Redundancy | None" = None,
) -> tuple[np.ndarray, np.ndarray]:
    """N = κ_h⁺ Gᵀ and b = κ_h⁺ (Ġᵀ u̇ − κ̇_h Θ̇_h), finger by finger.

    For finger i with contact lever arm r_i, Ġ_iᵀ u̇ = ω × (ω × r_i) is the
    centripetal acceleration of the object's material point at C_i, and κ̇_i Θ̇_i the
    bias acceleration of the fingertip's material point there (Eq. 5). κ_i⁺ is κ_i⁻¹
    for a finger of three joints, the minimum-norm κ_iᵀ (κ_i κ_iᵀ)⁻¹ for more, whose
    null-space motion :class:`Redundancy` sets.

    Args:
        hand: HandModel on a plant of the state's scalar type.
        context: that plant's context, already holding x.
        x: (nq + nv,) plant state.
        damping: None for the exact inverse, or (ε, λ_max) for the damped
            least-squares inverse κ_iᵀ (κ_i κ_iᵀ + λ_i² I)⁻¹ with λ_i from
            :func:`cybhand_drake.grasp_math.dls_damping`.
        redundancy: for fingers of more than three joints, their null-space motion.

    Returns:
        N (n, 6) and b (n,).
    """
    contacts = hand.contacts(context, x)
    kinematics = GraspKinematics(context, contacts, hand.finger_jacobians(context, contacts.p_TipC))
    return joint_motion(hand, kinematics, x, damping, redundancy)


@dataclass(frozen=True)
class Redundancy:
    """The null-space motion of fingers of more than three joints: b_i += (I − κ_i⁺ κ_i)(k_p (θ_rest − θ_i) − k_d θ̇_i).

    Attributes:
        rest: (n,) the posture the null-space motion pulls towards (the planned grasp's) [rad].
        kp: its stiffness [s⁻²]; kd: its damping [s⁻¹] (``gains.null_space_kp``, ``null_space_kd``).
    """

    rest: np.ndarray
    kp: float
    kd: float

    @classmethod
    def none(cls, hand: HandModel) -> "Redundancy":
        """No null-space motion (what a hand of three-joint fingers has anyway)."""
        return cls(np.zeros(hand.n), 0.0, 0.0)

    @property
    def gains(self) -> np.ndarray:
        return np.array([self.kp, self.kd], float)


def joint_motion(hand: HandModel, kinematics: GraspKinematics, x, damping=None, redundancy: Redundancy | None = None):
    """:func:`analytic_joint_motion` from contacts and Jacobians already evaluated at x."""
    blocks = kinematics.kappa
    r = kinematics.contacts.r
    bias = hand.jacobian_bias(kinematics.context, kinematics.contacts.p_TipC)
    omega = x[hand.nq :][hand.object_angular_v]
    centripetal = omega * (r @ omega)[:, None] - r * (omega @ omega)
    # Per finger, the right-hand sides [G_iᵀ | ω × (ω × r_i) − κ̇_i Θ̇_i] = [I | −[r_i]× | …], (F, 3, 7).
    rhs = np.concatenate([np.broadcast_to(np.eye(3), (hand.F, 3, 3)), -skew(r), (centripetal - bias)[:, :, None]], axis=2)
    kt = blocks.transpose(0, 2, 1)
    lam2 = np.zeros(hand.F)
    if damping is not None:
        sigma_min = np.linalg.svd(values_of(blocks), compute_uv=False)[:, -1]
        lam2 = np.array([dls_damping(s, *damping) ** 2 for s in sigma_min])
    if hand.J > 3:  # one solve for the motion and the null-space projector's κ_i⁺ κ_i: [rhs | κ_i]
        both = kt @ solve(blocks @ kt + lam2[:, None, None] * np.eye(3), np.concatenate([rhs, blocks], axis=2))
        sol, projector = both[:, :, :7], np.eye(hand.J) - both[:, :, 7:]
    elif damping is None:
        sol = solve(blocks, rhs)
    else:
        sol = kt @ solve(blocks @ kt + lam2[:, None, None] * np.eye(3), rhs)
    slots = hand.F * hand.J
    N, b = sol[:, :, :6].reshape(slots, 6), sol[:, :, 6].reshape(slots)
    if hand.J > 3:
        redundancy = redundancy or Redundancy.none(hand)
        q, v = x[hand.hand_q], x[hand.nq :][hand.hand_v]
        pull = hand.padded(redundancy.kp * (redundancy.rest - q) - redundancy.kd * v).reshape(hand.F, hand.J, 1)
        b = b + (projector @ pull).reshape(slots)
    return hand.unpadded(N), hand.unpadded(b)


def declare_mapper_ports(
    system: LeafSystem_, T: type, hand: HandModel, calc_motion: Callable[[Context, np.ndarray], np.ndarray]
) -> InputPort:
    """Declare the ports every mapper has, on a LeafSystem_[T] under construction.

    Args:
        system: the mapper, in its constructor.
        T: its scalar type (float or AutoDiffXd).
        hand: the HandModel (the sizes of the state and of the hand's joints).
        calc_motion: ``(context, x) -> (7n,)`` the stacked N and b (any scalar type:
            float, or AutoDiffXd objects) at the plant state x on the input port.

    Returns:
        the ``plant_state`` input port.
    """
    state_port = system.DeclareVectorInputPort("plant_state", hand.nq + hand.nv)

    def calc(context, value: BasicVector_[T]):
        value.SetFromVector(as_scalar(calc_motion(context, state_port.Eval(context)), T))

    system.DeclareVectorOutputPort("joint_motion", joint_motion_size(hand.n), calc, {state_port.ticket()})
    return state_port


@TemplateSystem.define("AnalyticMapper_", T_list=SCALARS)
def AnalyticMapper_(T):
    class Impl(LeafSystem_[T]):
        """κ_h⁻¹ computed from the model plant's kinematics, exact or damped least squares.

        In float the compiled :func:`cybhand_drake.kernels.mapper_motion` evaluates it;
        in AutoDiffXd, :func:`joint_motion` through Drake's kinematics.

        Args:
            hand: a float HandModel on the controller's model plant.
            damping: None (exact inverse) or (ε [m/rad], λ_max [m/rad]).
            redundancy: the null-space motion of fingers of more than three joints
                (default: none).
        """

        def _construct(self, hand: HandModel, damping=None, redundancy: Redundancy | None = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._hand_float = hand
            self._damping = damping
            if redundancy is None and hand.J > 3:
                raise ConfigError(f"a finger of hand {hand.description.name!r} has {hand.J} joints: the mapper needs a "
                                  "Redundancy (the posture their null-space motion pulls towards, and its gains)")  # fmt: skip
            self._redundancy = redundancy or Redundancy.none(hand)
            self._hand = hand.converted(T)
            if T is float:  # the compiled kernel's arguments after the state (λ_max = 0: exact inverse)
                self._kernel_args = (*hand.parameters.geometric, *(damping if damping is not None else (1.0, 0.0)),
                                     hand.padded(np.asarray(self._redundancy.rest, float)), self._redundancy.gains)  # fmt: skip
            self._state_port = declare_mapper_ports(self, T, hand, self._calc_motion)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._hand_float, other._damping, other._redundancy, converter=converter)

        def _calc_motion(self, context, x):
            if T is float:
                hand = self._hand_float
                return joint_motion_slots(hand, mapper_motion(hand.padded_state(x), *self._kernel_args), padded=False)
            N, b = joint_motion(self._hand, self._hand.kinematics(x), x, self._damping, self._redundancy)
            return np.concatenate([N.reshape(-1), b])

    return Impl


AnalyticMapper = AnalyticMapper_[None]
