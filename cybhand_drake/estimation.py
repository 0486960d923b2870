"""The object-state filter and the load identification, as compiled float arithmetic.

An error-state extended Kalman filter of the grasped object, and a recursive
least-squares identification of its mass and centre of mass, both stepped by
:class:`cybhand_drake.systems.object_filter.ObjectStateFilter`. No Drake system is here.

The filter
----------
Nominal state: the object's pose (quaternion R_WO, w x y z; p_WO [m]), its twist
(ω_WO [rad/s], v_WO [m/s], in W) and the offset b = (b_θ [rad], b_p [m]) between the
pose the hand's kinematics see and the true one. Error state (18): δθ, δp, δω, δv,
δb_θ, δb_p, with R_WO = exp([δθ]×) R̂_WO (world-frame rotation errors, as the camera's
noise and the controller's rotation error).

- **Process** (from the last posterior at t_k to now, t): the object's acceleration
  (a, α) is the controller's commanded one (Eq. 11's ü_c, which its F_b turns into a
  wrench with the identified load) as the actuators deliver it: through the same
  command delay and motor lag as the joint torques (not their torque limit or channel
  faults), sampled at every plant step, so that the prediction holds what acted over
  the plant's last step. Its white noise is what the hand cannot check of that delivery: the
  force readings' σ_f on each finger (the resolution at which it measures what it
  applies), the squeeze that the relative kinematic error ρ turns into a net force
  (ρ times each finger's squeeze), and the load's remaining uncertainty times g. The
  offset is a random walk whose step is ρ times how far the object moved (a hand
  whose links are 1 % off sees its fingertip error turn with the links). Not the
  measured wrench: its readings' noise (σ_f on each, 1.5 m/s² on the default object
  at every step) moves the estimate, and the loop moves the object in answer to it;
  the command is known exactly, and what it leaves unexplained (the PID integral's
  compensation of the model's force errors, a bias that does not move the object)
  the fingertips correct at every step. Measured on
  ``realistic`` (seed 0): 0.153 mm RMS tracking with the measured wrench, 0.099 mm
  with the delivered command.
- **Fingertips**, at every control step: each fingertip sphere centre S_i, by the
  nominal kinematics at the measured joint angles, lies a fingertip radius ρ_t from
  the object's surface placed at the kinematic pose (exp(b_θ) R̂_WO, p̂_WO + b_p).
  The residual is the signed distance d_i − ρ_t, a scalar per finger, exact under
  rolling; its noise σ_i² = (σ_θ² + s²/12) ‖J_Sᵢᵀ n_i‖² from the encoders' noise σ_θ
  and step s through the centre's Jacobian J_S. For a sphere the fingertips fix the
  position only; its attitude comes from the camera.
- **Or the joints' pose through a learned map** (``sensing.filter_kinematics: network``),
  in place of the fingertips: the pose of the kinematic frame that a forward map
  N(Θ)⁺ integrates from the readings' increments since the start
  (:class:`~cybhand_drake.systems.odometry.JointOdometry`), a 6-D measurement with H =
  [I₆ 0 I₆] and noise N⁺ (σ_θ² + s²/12) N⁺ᵀ: the increments telescope, so each reading's
  noise enters once (the first reading's, which it latches, as a constant offset), and
  the encoders' zero offsets cancel. Its drift from the truth, the
  map's error times the motion, is what the offset's random walk takes up.
- **Rolling**, at every control step: the object's twist that the joint rates imply
  when the contacts do not slip (the least-squares (ω, v) of κ_i Θ̇_i = v_WO + ω_WO ×
  r_i), a measurement of the twist with the measured rates' variance through that map.
  Without it a sphere's attitude would be seen by the late camera alone, and the
  attitude loop would close through the camera's latency. The rates are the angle
  readings' filtered differences, so what they say of v overlaps what the contact
  distances say; counting them as independent makes the velocity's variance
  optimistic, and the filter's errors low in the band the controller answers (without
  them its velocity error is 8 mm/s, with errors correlated over several steps, and the
  object shakes at that: measured with the former, measured-wrench process model,
  0.41 mm RMS on ``realistic`` against 0.14 mm with them).
  The consistency measured over each run says what that costs.
- **Camera**: a frame taken at t_f and delivered late is compared with the filter's
  own estimate at t_f (recorded by the camera when it took the frame), and that
  innovation corrects the current state through the current covariance (Larsen's
  approximation for a delayed measurement, exact while the state's error changes
  little over the latency; the fingertips pin the position at every step, so the
  camera mostly informs the slow offset and the attitude). Noise: the camera's σ_r, σ_p.
- Not modelled: slip (the contact distance holds with or without it, but a slipping
  grasp breaks the rigid object-and-offset picture). The contacts' penetration is: a
  sphere presses in by its last measured pressing force over the point stiffness.

The load
--------
Newton–Euler of the object, quasi-static in rotation, is linear in θ = (m, m c_O):
Σ φ_i = m (a − g) and Σ r_i × φ_i = (R_WO m c_O) × (a − g), with φ_i the fingertip
forces the hand measures (from its joint torques) and a the object's acceleration.
Over a window of T the force equation is integrated, ∫Σφ dt = m (Δv − g T), so the
acceleration enters as a velocity difference of the filter's estimate (no numerical
differentiation); at the end of each window θ is updated by a Kalman step on a static
state, with the force readings' noise σ_f² T h (G Gᵀ) (σ_f the sensors' noise, plus
the relative kinematic error ρ times the squeeze force).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cybhand_drake.kernels import contact_forces
from cybhand_drake.kernels.kinematics import _grasp_map, finger_kinematics, grasp_contacts
from cybhand_drake.kernels.linalg import _cross, _mv, _mtv, _quaternion_error, _quaternion_product, _small_rotation, _solve, quaternion_rotation

__all__ = [
    "ERROR_SIZE", "LOGGED", "LOGGED_SLICES", "MEMORY", "NOISE", "filter_step", "fingertip_measurements",
    "initial_memory", "pose_covariance", "load_step", "memory_size", "rolling_twist_map", "pose_error",
]

#: Size of the error state (δθ, δp, δω, δv, δb_θ, δb_p).
ERROR_SIZE = 18
_SIZES = (
    ("pose", 7), ("twist", 6), ("offset", 6), ("load", 4), ("acceleration", 6), ("frame_time", 1), ("time", 1),
    ("window", 10), ("covariance", ERROR_SIZE * ERROR_SIZE), ("load_covariance", 16),
)  # fmt: skip
_STARTS = np.cumsum([0] + [n for _, n in _SIZES])
#: Layout of the filter's memory, the ObjectStateFilter's discrete state and output:
#: name → slice. pose (7: w x y z, p_WO [m]), twist (6: ω_WO, v_WO), offset (6: b_θ
#: [rad], b_p [m]), load (4: m [kg], m c_O [kg m]), the object's acceleration the
#: prediction held over the step to this posterior (a_WO [m/s²], α_WO [rad/s²], in
#: W: the command as the actuators delivered it over the plant's last step), the time of the last
#: camera frame used [s], the time of this posterior [s], the load window's running
#: sums (∫Σφ dt, ∫Σ r × φ dt [N s, N m s], its start velocity v_WO [m/s], its length
#: [s]), the error covariance (18 × 18, row-major), the load covariance (4 × 4), and
#: last, each fingertip's pressing force at the last update [N]: F of them, the
#: memory's only part whose size depends on the hand (:func:`memory_size`).
MEMORY = {name: slice(int(a), int(b)) for (name, _), a, b in zip(_SIZES, _STARTS[:-1], _STARTS[1:])}
MEMORY["normal_forces"] = slice(int(_STARTS[-1]), None)  # (to the memory's end: the filter's output has the innovations after it)
_POSE, _TWIST, _OFFSET, _LOAD = (MEMORY[name].start for name in ("pose", "twist", "offset", "load"))
_ACCELERATION, _FRAME_TIME, _TIME, _WINDOW = (MEMORY[name].start for name in ("acceleration", "frame_time", "time", "window"))
_COV, _LOAD_COV, _NORMAL = (MEMORY[name].start for name in ("covariance", "load_covariance", "normal_forces"))


def memory_size(fingers: int) -> int:
    """Size of the filter's memory for a hand of ``fingers`` fingers (:data:`MEMORY`)."""
    return _NORMAL + fingers


_UPPER = np.triu_indices(6)
#: What of the memory a run logs (a selection of it, in this order): name → its indices
#: in the memory. The pose, the offset's position part, the load, the pose's 6 × 6
#: covariance block (its upper triangle, row by row) and the mass's variance.
LOGGED = {
    "pose": np.arange(MEMORY["pose"].start, MEMORY["pose"].stop),
    "offset_position": np.arange(MEMORY["offset"].start + 3, MEMORY["offset"].stop),
    "load": np.arange(MEMORY["load"].start, MEMORY["load"].stop),
    "pose_covariance": MEMORY["covariance"].start + ERROR_SIZE * _UPPER[0] + _UPPER[1],
    "mass_variance": np.array([MEMORY["load_covariance"].start]),
}
#: Where each of LOGGED lies in the logged selection.
LOGGED_SLICES = {name: slice(int(a), int(a) + len(v)) for (name, v), a in
                 zip(LOGGED.items(), np.cumsum([0] + [len(v) for v in LOGGED.values()]))}  # fmt: skip


def pose_covariance(logged) -> np.ndarray:
    """(n, 6, 6) the pose covariances of logged samples (columns of a LOGGED selection, (size, n))."""
    upper = np.asarray(logged)[LOGGED_SLICES["pose_covariance"]]
    n = upper.shape[1]
    out = np.zeros((n, 6, 6))
    out[:, _UPPER[0], _UPPER[1]] = upper.T
    out[:, _UPPER[1], _UPPER[0]] = upper.T
    return out


#: The filter's noise parameters (:func:`filter_step`'s ``noise``), in order.
NOISE = (
    "encoder_variance",  # σ_θ² + s²/12 [rad²]
    "camera_rotation",  # σ_r [rad]
    "camera_position",  # σ_p [m]
    "kinematic_error",  # ρ, relative [-]
    "force",  # σ_f of each measured fingertip force component [N]
    "load_window",  # T [s]
    "radius",  # the object's radius [m]: the lever of the offset's and the angular noise
    "rate_variance",  # of each measured joint rate [rad²/s²]
    "squeeze",  # the per-finger squeeze force [N]
    "stiffness",  # the contacts' point stiffness [N/m]: a sphere presses in by its force over it
    "offset_walk",  # the relative error [-] whose steps the offset's random walk takes (ρ, or a learned map's own)
)


@njit(cache=True, error_model="numpy")
def pose_error(true_quaternion, true_position, quaternion, position):
    """(δθ, δp) (6,) of a true pose against an estimate: R_true = exp([δθ]×) R̂, p_true = p̂ + δp."""
    out = np.empty(6)
    out[:3] = _quaternion_error(
        (true_quaternion[0], true_quaternion[1], true_quaternion[2], true_quaternion[3]),
        (quaternion[0], quaternion[1], quaternion[2], quaternion[3]),
    )
    out[3:] = true_position - position
    return out


@njit(cache=True, error_model="numpy")
def _apply(m, dx):
    """Add an error-state correction dx (18,) to the nominal state in memory m, in place."""
    q = _quaternion_product(_small_rotation(dx[0:3]), m[_POSE : _POSE + 4])
    m[_POSE : _POSE + 4] = q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    m[_POSE + 4 : _POSE + 7] += dx[3:6]
    m[_TWIST : _TWIST + 6] += dx[6:12]
    m[_OFFSET : _OFFSET + 6] += dx[12:18]


@njit(cache=True, error_model="numpy")
def _predict(m, P, dt, noise, dynamics):
    """Propagate the nominal state and the covariance by dt [s] under the delivered command.

    a and α are the memory's acceleration, held over the step; their white noise is
    what the force readings' σ_f, the kinematic error's share of the squeeze and the
    load's remaining uncertainty leave unchecked, through the identified mass m̂ and
    the object's inertia.
    """
    g = dynamics[0:3]
    R = np.empty((3, 3))
    quaternion_rotation(m[_POSE : _POSE + 4], R)
    I_W = R @ dynamics[3:12].reshape(3, 3) @ R.T.copy()
    mass = m[_LOAD]
    w = m[_TWIST : _TWIST + 3].copy()
    v = m[_TWIST + 3 : _TWIST + 6].copy()
    a = m[_ACCELERATION : _ACCELERATION + 3].copy()
    alpha = m[_ACCELERATION + 3 : _ACCELERATION + 6].copy()
    q = _quaternion_product(_small_rotation(dt * w + 0.5 * dt * dt * alpha), m[_POSE : _POSE + 4])
    m[_POSE : _POSE + 4] = q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    m[_POSE + 4 : _POSE + 7] += dt * v + 0.5 * dt * dt * a
    m[_TWIST : _TWIST + 3] += dt * alpha
    m[_TWIST + 3 : _TWIST + 6] += dt * a
    # P ← F P Fᵀ with F = I + dt (pose rows ← twist rows): rows, then columns.
    for k in range(6):
        P[k, :] += dt * P[6 + k, :]
    for k in range(6):
        P[:, k] += dt * P[:, 6 + k]
    # The accelerations' noise: F fingers' force readings (σ_f, plus the kinematic
    # error ρ of the squeeze), and the load's uncertainty times gravity.
    fingers = m.shape[0] - _NORMAL
    radius = noise[6]
    force2 = noise[4] ** 2 + (noise[3] * noise[8]) ** 2
    gravity = np.sqrt(g @ g)
    PL = m[_LOAD_COV : _LOAD_COV + 16].reshape(4, 4)
    first2 = max(PL[1, 1], PL[2, 2], PL[3, 3])
    inertia = min(I_W[0, 0], I_W[1, 1], I_W[2, 2])
    linear2 = (fingers * force2 + gravity * gravity * PL[0, 0]) / (mass * mass)
    angular2 = (fingers * radius * radius * force2 + gravity * gravity * first2) / (inertia * inertia)
    for k in range(6):
        s2 = angular2 if k < 3 else linear2
        i, j = k, 6 + k
        P[i, i] += 0.25 * dt**4 * s2
        P[i, j] += 0.5 * dt**3 * s2
        P[j, i] += 0.5 * dt**3 * s2
        P[j, j] += dt * dt * s2
    # The offset turns with the links: a step of ρ times the distance moved.
    moved = dt * (np.sqrt(v @ v) + radius * np.sqrt(w @ w))
    step2 = (noise[10] * moved) ** 2
    for k in range(3):
        P[12 + k, 12 + k] += step2 / (radius * radius)
        P[15 + k, 15 + k] += step2


@njit(cache=True, error_model="numpy")
def _update(m, P, H, residual, variance):
    """One scalar Kalman update: residual = z − h(x̂), H (18,) its Jacobian, in place (Joseph-free, symmetrised)."""
    PH = P @ H
    s = H @ PH + variance
    K = PH / s
    _apply(m, K * residual)
    for i in range(ERROR_SIZE):
        for j in range(ERROR_SIZE):
            P[i, j] -= K[i] * PH[j]
    return residual * residual / s


@njit(cache=True, error_model="numpy")
def _camera_update(m, P, frame, noise):
    """Fuse a camera frame: (15,) its pose, the filter's estimate recorded with it, its time.

    The frame is a measurement of the pose at its time stamp, which the innovation
    compares it with; it corrects the pose and the offset of now, not the twist (the
    covariance of now relates the twist to the pose of now, not to that of the frame's
    time), so the gain's twist rows are zero and P follows the Joseph form for that gain.
    """
    nu = pose_error(frame[0:4], frame[4:7], frame[7:11], frame[11:14])
    S = P[:6, :6].copy()
    R = np.empty(6)
    for k in range(3):
        R[k] = noise[1] ** 2
        R[3 + k] = noise[2] ** 2
    for k in range(6):
        S[k, k] += R[k]
    K = _solve(S, P[:6, :].copy()).T.copy()  # Kᵀ = S⁻¹ P[:6, :]
    K[6:12, :] = 0.0
    _apply(m, K @ nu)
    A = np.eye(ERROR_SIZE)
    A[:, :6] -= K
    P[:, :] = A @ P @ A.T.copy() + (K * R) @ K.T.copy()


@njit(cache=True, error_model="numpy")
def _contact_row(m, i, R_WB, p_WB, a_W, o_W, noise, p_TipS, box, half_size, tip_radius):
    """Fingertip i's contact-distance measurement at the nominal state in m.

    Returns:
        (H (18,), gap [m]: the sphere's signed distance from the surface less its radius,
        less the penetration its last measured pressing force makes (whose measurement
        is then 0); its noise variance [m²]).
    """
    J = a_W.shape[1]
    p_WS = p_WB[i, J - 1] + np.array(_mv(R_WB[i, J - 1], p_TipS[i]))
    b = m[_OFFSET : _OFFSET + 6]
    R = np.empty((3, 3))
    quaternion_rotation(_quaternion_product(_small_rotation(b[0:3]), m[_POSE : _POSE + 4]), R)
    p_k = m[_POSE + 4 : _POSE + 7] + b[3:6]
    p_OS = _mtv(R, (p_WS[0] - p_k[0], p_WS[1] - p_k[1], p_WS[2] - p_k[2]))
    if box:
        p_OC = np.empty(3)
        for k in range(3):
            p_OC[k] = min(max(p_OS[k], -half_size[k]), half_size[k])
        d = np.array([p_OS[0] - p_OC[0], p_OS[1] - p_OC[1], p_OS[2] - p_OC[2]])
        distance = np.sqrt(d @ d)
        n_O = d / distance
        gap = distance - tip_radius + max(m[_NORMAL + i], 0.0) / noise[9]
    else:
        distance = np.sqrt(p_OS[0] ** 2 + p_OS[1] ** 2 + p_OS[2] ** 2)
        n_O = np.array([p_OS[0], p_OS[1], p_OS[2]]) / distance
        p_OC = half_size[0] * n_O
        gap = distance - half_size[0] - tip_radius + max(m[_NORMAL + i], 0.0) / noise[9]
    n_W = _mv(R, (n_O[0], n_O[1], n_O[2]))
    lever = _cross(_mv(R, (p_OC[0], p_OC[1], p_OC[2])), n_W)
    H = np.zeros(ERROR_SIZE)
    for k in range(3):
        H[k] = H[12 + k] = -lever[k]
        H[3 + k] = H[15 + k] = -n_W[k]
    gain2 = 0.0  # ‖J_Sᵀ n‖²: the distance's sensitivity to the finger's joint angles
    for j in range(J):
        column = _cross((a_W[i, j, 0], a_W[i, j, 1], a_W[i, j, 2]),
                        (p_WS[0] - o_W[i, j, 0], p_WS[1] - o_W[i, j, 1], p_WS[2] - o_W[i, j, 2]))  # fmt: skip
        g = column[0] * n_W[0] + column[1] * n_W[1] + column[2] * n_W[2]
        gain2 += g * g
    return H, gap, noise[0] * gain2 + 1e-18


@njit(cache=True, error_model="numpy")
def fingertip_measurements(memory, angles, noise, X_PF, axis, X_MB, p_TipS, box, half_size, tip_radius):
    """The F contact-distance measurements at the nominal state in ``memory``, all at that state.

    Returns:
        (H (F, 18), gaps (F,) [m], variances (F,) [m²]): see :func:`filter_step`.
    """
    if angles.shape[0] != X_PF.shape[0] * X_PF.shape[1]:
        raise ValueError("the joint readings must be given in the hand's joint slots (HandModel.padded)")
    R_WB, p_WB, a_W, o_W = finger_kinematics(angles, X_PF, axis, X_MB)
    F = X_PF.shape[0]
    H = np.empty((F, ERROR_SIZE))
    gaps = np.empty(F)
    variances = np.empty(F)
    for i in range(F):
        H[i], gaps[i], variances[i] = _contact_row(memory, i, R_WB, p_WB, a_W, o_W, noise, p_TipS, box, half_size, tip_radius)
    return H, gaps, variances


@njit(cache=True, error_model="numpy")
def _fingertip_update(m, P, angles, noise, X_PF, axis, X_MB, p_TipS, box, half_size, tip_radius):
    """The F contact-distance measurements, one scalar update each, each at the state the one before left.

    Returns:
        (F,) each measurement's normalised innovation squared.
    """
    R_WB, p_WB, a_W, o_W = finger_kinematics(angles, X_PF, axis, X_MB)
    F = X_PF.shape[0]
    nis = np.empty(F)
    for i in range(F):
        H, gap, variance = _contact_row(m, i, R_WB, p_WB, a_W, o_W, noise, p_TipS, box, half_size, tip_radius)
        nis[i] = _update(m, P, H, -gap, variance)
    return nis


@njit(cache=True, error_model="numpy")
def rolling_twist_map(m, angles, X_PF, axis, X_MB, p_TipS, box, half_size):
    """M (6, n): the object's twist (ω_WO, v_WO) that joint rates imply when no contact slips, at the pose in memory m.

    The rows of (G Gᵀ)⁻¹ G κ_h (:func:`cybhand_drake.kernels.object_twist_from_joints`),
    reordered to the filter's twist order, at the measured angles (in the hand's F J
    joint slots, :meth:`~cybhand_drake.hand.HandModel.padded`; so are M's columns).
    """
    n = angles.shape[0]
    F, J = X_PF.shape[0], X_PF.shape[1]
    q = np.zeros(n + 7)
    q[:n] = angles
    q[n : n + 7] = m[_POSE : _POSE + 7]
    R_WB, p_WB, a_W, o_W = finger_kinematics(q, X_PF, axis, X_MB)
    _, _, r, kappa = grasp_contacts(q, R_WB, p_WB, a_W, o_W, p_TipS, box, half_size)
    G = _grasp_map(r)
    GK = np.zeros((6, n))  # G κ_h, block by block
    for i in range(F):
        for row in range(6):
            for j in range(J):
                GK[row, J * i + j] = G[row, 3 * i] * kappa[i, 0, j] + G[row, 3 * i + 1] * kappa[i, 1, j] + G[row, 3 * i + 2] * kappa[i, 2, j]
    M = _solve(G @ G.T.copy(), GK)  # rows (v, ω)
    out = np.empty((6, n))
    out[0:3] = M[3:6]
    out[3:6] = M[0:3]
    return out


@njit(cache=True, error_model="numpy")
def _rolling_update(m, P, angles, rates, noise, X_PF, axis, X_MB, p_TipS, box, half_size):
    """The twist the measured joint rates imply without slip, as a measurement of (ω, v), noise M Σ_Θ̇ Mᵀ."""
    M = rolling_twist_map(m, angles, X_PF, axis, X_MB, p_TipS, box, half_size)
    S = P[6:12, 6:12] + noise[7] * (M @ M.T.copy())
    K = _solve(S, P[6:12, :].copy()).T.copy()
    _apply(m, K @ (M @ rates - m[_TWIST : _TWIST + 6]))
    P -= K @ P[6:12, :].copy()


@njit(cache=True, error_model="numpy")
def load_step(
    memory: np.ndarray, dt: float, angles: np.ndarray, contact_torque: np.ndarray, noise: np.ndarray, gravity: np.ndarray,
    X_PF: np.ndarray, axis: np.ndarray, X_MB: np.ndarray, p_TipS: np.ndarray, box: bool, half_size: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The memory with the measured pressing forces stored and, identifying, the load window advanced by dt [s].

    At the window's end θ = (m, m c_O) is updated. Run in the filter's discrete update,
    after the posterior: the measured forces of a step reach the contact distances and
    the load one control period later, so that the filter's output (which the
    controller reads) does not depend on the contact torques of the same step (they
    depend on the torque the controller applies).

    Args:
        memory: (memory_size(F),) a posterior.
        dt: the time the window advances [s].
        angles: (F J,) measured joint angles [rad], in the hand's joint slots
            (:meth:`~cybhand_drake.hand.HandModel.padded`; for a hand of even fingers, its n angles).
        contact_torque: (F J,) measured τ_c [N m], likewise.
        noise: (11,) the values of :data:`NOISE`.
        gravity: (3,) [m/s²].
        X_PF: (F, J, 4, 4) joint parent frames; with the five below,
            :attr:`cybhand_drake.kernels.HandParameters.geometric`.
        axis: (F, J, 3) joint axes.
        X_MB: (F, J, 4, 4) link body frames.
        p_TipS: (F, 3) fingertip sphere centres in the distal links [m].
        box: whether the object is a box (else a sphere).
        half_size: (3,) the object's half extents [m].

    Returns:
        (memory_size(F),) the memory after the step.
    """
    if angles.shape[0] != X_PF.shape[0] * X_PF.shape[1]:
        raise ValueError("the joint readings must be given in the hand's joint slots (HandModel.padded)")
    m = memory.copy()
    # At the kinematic pose: the contacts and their lever arms as the hand's own
    # kinematics place them, so that a kinematic error common to the fingertips (the
    # offset) does not turn the squeeze into a moment.
    n = angles.shape[0]
    q = np.zeros(n + 7)
    q[:n] = angles
    b = m[_OFFSET : _OFFSET + 6]
    q[n : n + 4] = _quaternion_product(_small_rotation(b[0:3]), m[_POSE : _POSE + 4])
    q[n + 4 : n + 7] = m[_POSE + 4 : _POSE + 7] + b[3:6]
    R_WB, p_WB, a_W, o_W = finger_kinematics(q, X_PF, axis, X_MB)
    _, n_W, r, kappa = grasp_contacts(q, R_WB, p_WB, a_W, o_W, p_TipS, box, half_size)
    phi = contact_forces(kappa, contact_torque)
    F = X_PF.shape[0]
    for i in range(F):  # the fingertips press against the outward normal
        m[_NORMAL + i] = -(phi[3 * i] * n_W[i, 0] + phi[3 * i + 1] * n_W[i, 1] + phi[3 * i + 2] * n_W[i, 2])
    if noise[5] <= 0:
        return m
    wrench = np.zeros(6)  # the measured Σφ [N], Σ r × φ about O [N m], in W
    for i in range(F):
        f = (phi[3 * i], phi[3 * i + 1], phi[3 * i + 2])
        moment = _cross((r[i, 0], r[i, 1], r[i, 2]), f)
        for k in range(3):
            wrench[k] += f[k]
            wrench[3 + k] += moment[k]
    w = m[_WINDOW : _WINDOW + 10]
    w[0:6] += dt * wrench
    w[9] += dt
    if w[9] < noise[5] - 1e-9:
        return m
    T = w[9]
    d = m[_TWIST + 3 : _TWIST + 6] - w[6:9] - T * gravity  # ∫(a − g) dt over the window
    R = np.empty((3, 3))
    quaternion_rotation(m[_POSE : _POSE + 4], R)
    # y = Φ θ: ∫Σφ = m d; ∫Σ r × φ = (R m c_O) × d = −[d]× R (m c_O).
    Phi = np.zeros((6, 4))
    Phi[0:3, 0] = d
    skew = np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
    Phi[3:6, 1:4] = -skew @ R
    G = _grasp_map(r)
    sigma2 = noise[4] ** 2 + (noise[3] * noise[8]) ** 2
    # A sum of T / h readings, each held for h: variance σ² h T per component.
    Ry = (sigma2 * dt * T) * (G @ G.T.copy())
    theta = m[_LOAD : _LOAD + 4]
    PL = m[_LOAD_COV : _LOAD_COV + 16].reshape(4, 4).copy()
    S = Phi @ PL @ Phi.T.copy() + Ry
    Kt = _solve(S, Phi @ PL)  # Kᵀ = S⁻¹ Φ P
    y = w[0:6].copy()
    K = Kt.T.copy()
    theta += K @ (y - Phi @ theta)
    PL -= K @ (Phi @ PL)
    m[_LOAD_COV : _LOAD_COV + 16] = PL.ravel()
    w[0:6] = 0.0
    w[6:9] = m[_TWIST + 3 : _TWIST + 6]
    w[9] = 0.0
    return m


@njit(cache=True, error_model="numpy")
def _joint_pose_update(m, P, joint_pose, noise):
    """Fuse the pose the joints give through a learned forward map: joint_pose (43,) its pose, then Σ (6 × 6 row-major).

    The pose is that of the kinematic frame (exp(b_θ) R̂_WO, p̂_WO + b_p), as the contact
    distances' is: H = [I₆ 0 I₆]. Σ is the map's gain on the readings (N⁺ N⁺ᵀ), times
    the readings' variance.
    """
    b = m[_OFFSET : _OFFSET + 6]
    q = _quaternion_product(_small_rotation(b[0:3]), m[_POSE : _POSE + 4])
    nu = pose_error(joint_pose[0:4], joint_pose[4:7], q, m[_POSE + 4 : _POSE + 7] + b[3:6])
    PH = P[:, 0:6] + P[:, 12:18]  # P Hᵀ
    S = PH[0:6, :] + PH[12:18, :] + noise[0] * joint_pose[7:43].reshape(6, 6) + 1e-18 * np.eye(6)
    K = _solve(S, PH.T.copy()).T.copy()  # Kᵀ = S⁻¹ H P
    _apply(m, K @ nu)
    P -= K @ PH.T.copy()


@njit(cache=True, error_model="numpy")
def filter_step(
    memory: np.ndarray, t: float, angles: np.ndarray, rates: np.ndarray, frame: np.ndarray, joint_pose: np.ndarray,
    noise: np.ndarray, dynamics: np.ndarray,
    X_PF: np.ndarray, axis: np.ndarray, X_MB: np.ndarray, p_TipS: np.ndarray, box: bool, half_size: np.ndarray,
    tip_radius: float,
) -> np.ndarray:  # fmt: skip
    """The filter's posterior at time t from its memory (the posterior at its own time t_k).

    Args:
        memory: (memory_size(F),) the last posterior (see :data:`MEMORY`).
        t: now [s]; at t_k itself the memory is returned unchanged (a measurement is used once).
        angles: (F J,) measured joint angles [rad], in the hand's joint slots
            (:meth:`~cybhand_drake.hand.HandModel.padded`; for a hand of even fingers, its n angles).
        rates: (F J,) measured joint rates [rad/s], likewise.
        frame: (15,) the camera's latest delivered frame (pose, the estimate recorded
            with it, its time [s]), or time −∞ for none.
        joint_pose: (0,) for the fingertips' contact distances through the kinematics
            below; or (43,) the pose a learned forward map integrates from the readings
            (w x y z, p [m]) and its gain N⁺N⁺ᵀ (6 × 6 row-major, [m²/rad², …]), fused
            in their place (:class:`~cybhand_drake.systems.odometry.JointOdometry`).
        noise: (11,) the values of :data:`NOISE`.
        dynamics: (12,) gravity g (3,) [m/s²], the object's rotational inertia about O
            in O (3 × 3 row-major) [kg m²].
        X_PF: (F, J, 4, 4) joint parent frames; with the five below,
            :attr:`cybhand_drake.kernels.HandParameters.geometric`.
        axis: (F, J, 3) joint axes.
        X_MB: (F, J, 4, 4) link body frames.
        p_TipS: (F, 3) fingertip sphere centres in the distal links [m].
        box: whether the object is a box (else a sphere).
        half_size: (3,) the object's half extents [m].
        tip_radius: ρ_t [m].

    Returns:
        (memory_size(F) + F,) the posterior at t (its time t), then the F fingertips'
        normalised innovations squared (zero with a ``joint_pose``).
    """
    if angles.shape[0] != X_PF.shape[0] * X_PF.shape[1]:
        raise ValueError("the joint readings must be given in the hand's joint slots (HandModel.padded)")
    size = memory.shape[0]
    out = np.empty(size + X_PF.shape[0])
    out[size:] = 0.0
    m = out[:size]
    m[:] = memory
    dt = t - memory[_TIME]
    if dt <= 1e-9:
        return out
    P = memory[_COV:_LOAD_COV].reshape(ERROR_SIZE, ERROR_SIZE).copy()
    _predict(m, P, dt, noise, dynamics)
    if frame[14] > memory[_FRAME_TIME]:
        _camera_update(m, P, frame, noise)
        m[_FRAME_TIME] = frame[14]
    if joint_pose.shape[0] > 0:
        _joint_pose_update(m, P, joint_pose, noise)
    else:
        out[size:] = _fingertip_update(m, P, angles, noise, X_PF, axis, X_MB, p_TipS, box, half_size, tip_radius)
    _rolling_update(m, P, angles, rates, noise, X_PF, axis, X_MB, p_TipS, box, half_size)
    P = 0.5 * (P + P.T)
    m[_COV:_LOAD_COV] = P.ravel()
    m[_TIME] = t
    return out


def initial_memory(
    fingers: int, pose: np.ndarray, covariance: np.ndarray, load: np.ndarray, load_covariance: np.ndarray,
    pressing: float, t0: float = 0.0,
) -> np.ndarray:  # fmt: skip
    """The filter's memory at the start: the object at rest at ``pose``, no frame used yet.

    Args:
        fingers: F, the hand's.
        pose: (7,) the object's pose: quaternion w x y z, p_WO [m].
        covariance: (18, 18) of the error state.
        load: (4,) θ = (m [kg], m c_O [kg m]).
        load_covariance: (4, 4).
        pressing: each fingertip's pressing force [N] (the planned squeeze).
        t0: the posterior's time t_k [s].
    """
    memory = np.zeros(memory_size(fingers))
    memory[MEMORY["normal_forces"]] = pressing
    memory[MEMORY["pose"]] = pose
    memory[MEMORY["load"]] = load
    memory[MEMORY["frame_time"]] = -1e9
    memory[MEMORY["time"]] = t0
    memory[MEMORY["covariance"]] = np.ravel(covariance)
    memory[MEMORY["load_covariance"]] = np.ravel(load_covariance)
    return memory
