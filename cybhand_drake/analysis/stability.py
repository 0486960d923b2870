"""Stability and frequency analysis of the linearised closed loop.

Every function takes a :class:`cybhand_drake.analysis.linearize.LinearModel`, which is
discrete-time (one step of dt). Stability is read from the per-step eigenvalues λ:
inside the unit circle is stable; s = ln(λ)/dt gives the continuous-time rate.

Neutral modes. A grasp held by regularised friction and an Eq. 11 controller is not an
isolated equilibrium. The controller regulates the object, not where the fingertips
sit on it, so each fingertip can roll over the surface (two directions per finger: 2F
modes, eight for the default hand); and the part of the internal-force integral outside
the null space of G is never updated, while the pose integral balances whatever wrench
it adds (six modes). A finger of more than three joints adds no neutral mode: its
motion in the null space of its Jacobian is pulled to the grasp's posture
(``gains.null_space_kp``). These 2F + 6 eigenvalues (14 for the default hand) lie
within about 1e-5 of λ = 1 and move the state along
the set of grasps at rest. They are reported apart as *neutral*: a mode is neutral
when |ln λ| / dt < ``neutral_rate`` (default 0.05 s⁻¹, time constants beyond 20 s,
four runs of the paper's trajectory). The ideal loop's next mode is at 2 s⁻¹; a plant
that differs from the controller's model (the realistic scenario) turns the rolling
directions into drifts of a few thousandths per second, which this keeps apart. The
loop is called stable when every other mode is strictly inside the unit circle and no
neutral mode grows faster than that rate.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.analysis.linearize import (
    LinearizationWarning,
    LinearModel,
    OperatingPoint,
    build_linearization_loop,
    find_operating_point,
    linearize,
    operating_point_at,
)

__all__ = [
    "NEUTRAL_RATE",
    "Mode",
    "StabilityReport",
    "analyse_stability",
    "GainSweep",
    "gain_sweep",
    "with_gains",
    "actuator_margins",
    "pose_response",
]

#: Modes slower than this, in |ln λ|/dt [1/s], are neutral (see the module docstring).
NEUTRAL_RATE = 0.05


@dataclass
class Mode:
    """One eigenmode of A.

    Attributes:
        eigenvalue: λ (per step).
        rate: Re(s) = ln|λ| / dt [1/s]; negative decays.
        frequency_hz: |Im(s)| / 2π [Hz].
        damping_ratio: −Re(s)/|s| (1 for a real decaying mode).
        neutral: whether the mode is neutral.
        states: [(state label, participation factor)], largest first; participation
            factors |w_j v_j| (left and right eigenvectors, w·v = 1) are unit-free and
            sum to 1 over the states.
    """

    eigenvalue: complex
    rate: float
    frequency_hz: float
    damping_ratio: float
    neutral: bool
    states: list

    def as_dict(self) -> dict:
        return {
            "eigenvalue": [float(np.real(self.eigenvalue)), float(np.imag(self.eigenvalue))],
            "modulus": float(abs(self.eigenvalue)),
            "rate_per_s": self.rate,
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "neutral": self.neutral,
            "states": [[name, float(p)] for name, p in self.states],
        }


@dataclass
class StabilityReport:
    """What the eigenvalues say.

    Attributes:
        eigenvalues: (n,) λ of A, largest modulus first.
        neutral: (n,) bool, neutral modes (see NEUTRAL_RATE).
        spectral_radius: max |λ| over all modes, neutral ones included.
        spectral_radius_regulated: max |λ| over the non-neutral modes.
        max_neutral_rate: fastest growth among the neutral modes [1/s] (≤ 0 if none grows).
        stable: spectral_radius_regulated < 1 and max_neutral_rate ≤ neutral_rate.
        dominant_modes: the slowest non-neutral modes (largest |λ|), as Mode.
        neutral_modes: the neutral modes, as Mode.
    """

    eigenvalues: np.ndarray
    neutral: np.ndarray
    spectral_radius: float
    spectral_radius_regulated: float
    max_neutral_rate: float
    stable: bool
    dominant_modes: list
    neutral_modes: list


def _participation(A: np.ndarray):
    """(eigenvalues, participation factors (n states, n modes)) of A.

    From the left and right eigenvectors of each mode, |w_k v_k| normalised, without
    inverting the matrix of right eigenvectors: shift registers (a camera's frame
    buffer, a command delay) make the eigenvalue 0 defective and that matrix singular.
    """
    lam, left, right = scipy.linalg.eig(A, left=True, right=True)
    P = np.abs(left.conj() * right)
    return lam, P / np.maximum(P.sum(axis=0, keepdims=True), np.finfo(float).tiny)


def analyse_stability(model: LinearModel, *, neutral_rate: float = NEUTRAL_RATE, num_modes: int = 6,
                      num_states: int = 4) -> StabilityReport:
    """Eigenvalues, the stability verdict, and the dominant and neutral modes.

    Args:
        model: the linear model.
        neutral_rate: threshold of neutral modes [1/s].
        num_modes: how many dominant (slowest regulated) modes to describe.
        num_states: how many states to name per mode.
    """
    lam, P = _participation(model.A)
    order = np.argsort(-np.abs(lam), kind="stable")
    lam, P = lam[order], P[:, order]
    with np.errstate(divide="ignore", invalid="ignore"):  # λ = 0 (a shift register's): s = −∞, dies at once
        s = np.where(lam == 0, complex(-np.inf, 0.0), np.log(lam.astype(complex)) / model.dt)
    neutral = np.abs(s) < neutral_rate
    regulated = np.abs(lam[~neutral])
    radius_regulated = float(regulated.max()) if regulated.size else 0.0
    max_neutral = float(np.real(s[neutral]).max()) if neutral.any() else -np.inf

    def mode(k):
        top = np.argsort(-P[:, k])[:num_states]
        return Mode(
            eigenvalue=complex(lam[k]),
            rate=float(np.real(s[k])),
            frequency_hz=float(abs(np.imag(s[k])) / (2 * np.pi)),
            damping_ratio=float(-np.real(s[k]) / abs(s[k])) if abs(s[k]) > 0 else 0.0,
            neutral=bool(neutral[k]),
            states=[(model.state_labels[j], float(P[j, k])) for j in top],
        )

    # One of each complex-conjugate pair is enough.
    picked = [k for k in np.flatnonzero(~neutral) if np.imag(lam[k]) >= 0][:num_modes]
    return StabilityReport(
        eigenvalues=lam,
        neutral=neutral,
        spectral_radius=float(np.abs(lam).max()),
        spectral_radius_regulated=radius_regulated,
        max_neutral_rate=max_neutral,
        stable=bool(radius_regulated < 1.0 and max_neutral <= neutral_rate),
        dominant_modes=[mode(k) for k in picked],
        neutral_modes=[mode(k) for k in np.flatnonzero(neutral) if np.imag(lam[k]) >= 0],
    )


@dataclass
class GainSweep:
    """Stability over a grid of Kp × Kd (the same gain on all six axes).

    Attributes:
        kp: (a,) Kp values [s⁻²]; kd: (b,) Kd values [s⁻¹].
        spectral_radius: (a, b) regulated spectral radius (neutral modes left out).
        stable: (a, b) verdict of :func:`analyse_stability`.
        residual: (a, b) ‖f(x*) − x*‖∞ per step at the shared operating point.
        ki: the integral gain kept fixed [s⁻³].
    """

    kp: np.ndarray
    kd: np.ndarray
    spectral_radius: np.ndarray
    stable: np.ndarray
    residual: np.ndarray
    ki: tuple

    def unstable_gains(self) -> list[tuple[float, float]]:
        """(Kp, Kd) pairs called unstable."""
        return [(float(self.kp[i]), float(self.kd[j])) for i, j in zip(*np.nonzero(~self.stable))]


def with_gains(config: ScenarioConfig, kp: float | None = None, kd: float | None = None) -> ScenarioConfig:
    """The scenario with Kp and/or Kd set to one value on all six axes."""
    gains = config.gains
    if kp is not None:
        gains = dataclasses.replace(gains, kp=(float(kp),) * 6)
    if kd is not None:
        gains = dataclasses.replace(gains, kd=(float(kd),) * 6)
    return dataclasses.replace(config, gains=gains)


def gain_sweep(config: ScenarioConfig, kp_values: Sequence[float], kd_values: Sequence[float], *,
               operating_point: OperatingPoint | None = None, neutral_rate: float = NEUTRAL_RATE,
               progress: Callable[[int, int], None] | None = None) -> GainSweep:  # fmt: skip
    """Linearise the loop at every (Kp, Kd) of a grid and classify it.

    All grid points are linearised at one operating point: the grasp settled under the
    scenario's own gains (its pose error is ≈ 0, so the equilibrium does not depend on
    Kp and Kd; the residual is recorded per point). A loop that is unstable could not
    be settled at its own gains in the first place.

    Args:
        config: the scenario (Ki, the mapper, the plant and the grasp come from it).
        kp_values: the grid's Kp values [s⁻²].
        kd_values: its Kd values [s⁻¹].
        operating_point: default :func:`find_operating_point` of ``config``'s loop.
        progress: optional callable(done, total).
    """
    kp_values, kd_values = np.asarray(kp_values, float), np.asarray(kd_values, float)
    if kp_values.size == 0 or kd_values.size == 0:
        raise ConfigError("a gain sweep needs at least one Kp and one Kd")
    if operating_point is None:
        operating_point = find_operating_point(build_linearization_loop(config))
    shape = (kp_values.size, kd_values.size)
    radius, stable, residual = np.zeros(shape), np.zeros(shape, bool), np.zeros(shape)
    for i, kp in enumerate(kp_values):
        for j, kd in enumerate(kd_values):
            loop = build_linearization_loop(with_gains(config, kp, kd))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", LinearizationWarning)  # the residual is recorded instead
                model = linearize(loop, operating_point=operating_point_at(loop, operating_point.x))
            report = analyse_stability(model, neutral_rate=neutral_rate, num_modes=0)
            radius[i, j], stable[i, j] = report.spectral_radius_regulated, report.stable
            residual[i, j] = model.operating_point.residual_norm
            if progress is not None:
                progress(i * shape[1] + j + 1, shape[0] * shape[1])
    return GainSweep(kp=kp_values, kd=kd_values, spectral_radius=radius, stable=stable, residual=residual,
                     ki=config.gains.ki)


def pose_response(model: LinearModel, *, duration: float = 0.5) -> dict:
    """Per-axis step and frequency figures of object pose in → object pose out.

    Args:
        model: a model from the input ``object_pose_offset`` to the output ``object_pose``.
        duration: length of the step responses [s].

    Returns:
        dict axis → {dc_gain, peak_gain, peak_frequency_hz, bandwidth_hz (−3 dB),
        rise_time_s, settling_time_s, overshoot_percent} for the diagonal channel
        (desired x → actual x, …, desired yaw → actual rotation about z).
    """
    import control

    if model.input_name != "object_pose_offset" or model.output_name != "object_pose":
        raise ConfigError("pose_response needs a model from object_pose_offset to object_pose")
    system = model.to_control()
    nyquist = np.pi / model.dt
    omega = np.logspace(-1, np.log10(nyquist) - 1e-3, 400)
    t = np.arange(0.0, duration + model.dt / 2, model.dt)
    out = {}
    for j, axis in enumerate(("x", "y", "z", "roll", "pitch", "yaw")):
        siso = system[j, j]
        magnitude = np.abs(siso(np.exp(1j * omega * model.dt)))
        response = control.step_response(siso, T=t)
        info = control.step_info(response.outputs, response.time)
        below = np.flatnonzero(magnitude < magnitude[0] / np.sqrt(2))
        out[axis] = {
            "dc_gain": float(np.real(siso(1.0))),
            "peak_gain": float(magnitude.max()),
            "peak_frequency_hz": float(omega[np.argmax(magnitude)] / (2 * np.pi)),
            "bandwidth_hz": float(omega[below[0]] / (2 * np.pi)) if below.size else None,
            "rise_time_s": float(info["RiseTime"]),
            "settling_time_s": float(info["SettlingTime"]),
            "overshoot_percent": float(info["Overshoot"]),
        }
    return out


def actuator_margins(model: LinearModel, *, num_frequencies: int = 2000) -> list[dict]:
    """Loop-at-a-time robustness margins at each joint actuator, from the sensitivity peak.

    The loop is opened at one actuator with the other eleven closed. With d_j the
    torque disturbance added at joint j and τ_j the controller's torque there, the
    closed loop gives T_j = ∂τ_j/∂d_j = −L_j / (1 + L_j), so the sensitivity is
    S_j = 1/(1 + L_j) = 1 + T_j, exactly, from the closed-loop model. Opening one
    joint can leave the rest unstable (a free joint pushed by contact), which makes
    classical crossover margins of L_j ambiguous; the modulus margin
    s_m = 1/max|S_j| is not, and it guarantees the gain margins
    [M_s/(M_s + 1), M_s/(M_s − 1)] and a phase margin of at least 2 arcsin(s_m/2).

    Args:
        model: a model from the input ``joint_torque_disturbance`` to the output ``joint_torque``.
        num_frequencies: frequency grid up to Nyquist (log-spaced from 0.01 Hz).

    Returns:
        one dict per joint: joint, sensitivity_peak M_s, peak_frequency_hz,
        modulus_margin, gain_margin_low, gain_margin_high (factors on the actuator
        gain; inf when M_s ≤ 1), phase_margin_deg (guaranteed lower bound).
    """
    if model.input_name != "joint_torque_disturbance" or model.output_name != "joint_torque":
        raise ConfigError("actuator_margins needs a model from joint_torque_disturbance to joint_torque")
    omega = np.logspace(np.log10(2 * np.pi * 0.01), np.log10(np.pi / model.dt), num_frequencies)
    system = model.to_control()
    response = system(np.exp(1j * omega * model.dt))  # (p, m, frequencies)
    rows = []
    for j, label in enumerate(model.output_labels):
        magnitude = np.abs(1.0 + response[j, j])
        ms = float(magnitude.max())
        sm = 1.0 / ms
        rows.append(
            {
                "joint": label.split(" ")[0].removeprefix("tau_"),
                "sensitivity_peak": ms,
                "peak_frequency_hz": float(omega[np.argmax(magnitude)] / (2 * np.pi)),
                "modulus_margin": sm,
                "gain_margin_low": ms / (ms + 1.0),
                "gain_margin_high": ms / (ms - 1.0) if ms > 1.0 else float("inf"),
                "phase_margin_deg": float(np.degrees(2 * np.arcsin(min(sm, 2.0) / 2))),
            }
        )
    return rows
