"""The loop at singular postures: the object pushed away from the palm until a finger straightens, each mapper there.

For each shipped hand, on the ideal scenario with the reach check's threshold
``grasp.singular_sigma`` lowered to ``--sigma`` (default 10⁻⁵ m/rad, so that a posture
near a straight finger is simulated rather than refused):

1. **The static curve.** The object's rest pose is translated along the direction from
   the palm to the object, in steps of ``--step``, and the fingers solved for their
   contacts at each from the last (:func:`~cybhand_drake.grasp.solve_fingers`, the
   grasp's contact points fixed on the object): the smallest finger singular value
   σ_min against the push, up to the first push no finger can follow (its reach, found
   to 1 µm by halving the last step).
2. **The rolling curve.** In the loop the fingertips roll over the object, so a finger
   straightens later than with its contact fixed, and the fixed-contact check that
   :func:`~cybhand_drake.simulation.simulate` makes refuses every push past the static
   reach. The loop itself is the check that rolls: the exact inverse's run (the paper's
   5 s sinusoid along the push, out and back over 2.5 s) at pushes of ``ROLLING_REACH``
   times the static reach, its reference given to the loop so that the fixed-contact
   check is not made, each run's smallest σ_min, up to the first push the loop does not
   hold.
3. **The runs.** At the pushes where the rolling curve reaches each σ of ``TARGETS``
   (interpolated), and at the first push the exact inverse does not hold (where its finger
   comes nearest to straight), the same trajectory with the exact inverse (``analytic``), damped
   least squares (``dls``) and the hand's network (``neural``). Each run's status,
   smallest σ_min along it, RMS position error, and its largest joint torque over the
   0.5 s about the push's peak (t = 1.25 s).
4. **The fingertip grasp.** The hand's own grasp touches the object with the side of each
   fingertip, so a finger straightened to its last joint's lower limit keeps its contact
   off the line of its links, and σ_min stops there (3-4 mm/rad on the default and the
   three-finger hands). In the fingertip grasp (:func:`fingertip_grasp`) the first finger
   is nearly straight with its contact on its fingertip's pole: pushed away from the palm
   by ``TIP_PUSHES``, it reaches its limit with the contact on the line of its links,
   where κ_i loses a direction. Every mapper at each push, as in 3.

Writes ``singular.json`` and ``singular.png`` into ``--out`` and prints the table.

    python benchmarks/singular.py [--hand cybhand] [--sigma 1e-5] [--step 0.25e-3] [--out bench-results]
"""

from __future__ import annotations

import argparse
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from pydrake.math import RigidTransform, RollPitchYaw

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop, make_hand
from cybhand_drake.errors import CybhandError, GraspError
from cybhand_drake.grasp import min_singular_values, solve_fingers
from cybhand_drake.hands import shipped_hands
from cybhand_drake.simulation import environment, simulate
from cybhand_drake.systems.neural import OutOfDistributionWarning
from cybhand_drake.systems.trajectory import SinusoidReference

from common import save_json

#: The smallest finger singular values the runs are taken to [m/rad].
TARGETS = (8e-3, 4e-3, 2e-3, 1e-3)
#: The mappers compared, and each one's marker in the figure; each hand's colour there.
MAPPERS = ("analytic", "dls", "neural")
MARKERS = {"analytic": "o", "dls": "s", "neural": "^"}
COLORS = ("tab:blue", "tab:orange", "tab:green")
#: The pushes of the rolling curve, in units of the static reach.
ROLLING_REACH = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8, 2.0, 2.25, 2.5)
#: The trajectory's period [s]; each run lasts half of it, out to the push and back.
PERIOD = 5.0
#: Half-width of the window about the push's peak in which the largest joint torque is taken [s].
PEAK_WINDOW = 0.25
#: The fingertip grasp's pushes away from the palm, from its rest [m].
TIP_PUSHES = (0.25e-3, 0.5e-3, 1e-3, 2e-3)
#: How far short of its pole posture the fingertip grasp rests [m]; the contact elevation's step towards the
#: equator [rad] while the planner refuses it (fingertips that overlap), at most ``ELEVATION_TRIES`` times.
TIP_BACKOFF, ELEVATION_STEP, ELEVATION_TRIES = 0.5e-3, 0.05, 4


def _config(hand: str, sigma: float, push=(0.0, 0.0, 0.0), controller: str = "analytic", grasp: dict | None = None) -> ScenarioConfig:
    return ScenarioConfig.from_dict({"controller": controller, "grasp": {"hand": hand, "singular_sigma": sigma, **(grasp or {})},
                                     "trajectory": {"amplitude": [*push, 0.0, 0.0, 0.0], "period": PERIOD},
                                     "simulation": {"duration": PERIOD / 2}})  # fmt: skip


def fingertip_grasp(hand: str, sigma: float) -> dict:
    """The grasp on the fingertips' poles: ``object_position`` [m], ``contact_elevation`` [rad] and the push's ``direction``
    (away from the palm, in W), or why there is none.

    The first finger's abduction at zero and its joints after the second at their lower
    limits (as straight as they go); its second joint is solved (Brent) so that the
    object's centre, a fingertip radius plus the object's radius along the distal link
    beyond the sphere centre, lies above the rest object position (the pole posture:
    the contact on the line of the links). The grasp rests ``TIP_BACKOFF`` below that
    centre, with every contact at the elevation of the distal link's axis, or nearer the
    equator by ``ELEVATION_STEP`` while the planner refuses.
    """
    from scipy.optimize import brentq

    model, grasp = make_hand(_config(hand, sigma))
    context = model.plant.CreateDefaultContext()
    rest, reach = grasp.X_WO.translation(), model.geometry.tip_radius + float(np.max(model.geometry.object_half_size))
    finger = model.finger_joints[0]
    towards = model.kinematics(np.r_[grasp.q, np.zeros(model.nv)]).contacts.p_WS[0][:2] - rest[:2]  # (horizontal, to the finger)
    towards /= np.linalg.norm(towards)
    q, slots = grasp.q.copy(), model.hand_q[finger]
    q[slots[0]], q[slots[2:]] = 0.0, model.joint_lower[finger][2:]

    def centre(angle: float) -> np.ndarray:
        q[slots[1]] = angle
        model.plant.SetPositions(context, q)
        X = model.plant.EvalBodyPoseInWorld(context, model.tip_bodies[0])
        return X @ model.geometry.p_TipS[0] + reach * X.rotation().matrix()[:, 2], X.rotation().matrix()[:, 2]

    def off_axis(angle: float) -> float:  # the centre's horizontal distance from above the rest position, towards the finger
        return float((centre(angle)[0][:2] - rest[:2]) @ towards)

    angles = np.linspace(model.joint_lower[finger][1], model.joint_upper[finger][1], 201)
    values = [off_axis(a) for a in angles]
    change = next((k for k in range(len(angles) - 1) if values[k] * values[k + 1] <= 0), None)
    if change is None:
        return {"refused": "no posture of its second joint puts the object on the first finger's axis"}
    pole, axis = centre(brentq(off_axis, angles[change], angles[change + 1], xtol=1e-9))
    position = [float(rest[0]), float(rest[1]), float(pole[2] - TIP_BACKOFF)]
    elevation = float(np.arcsin(np.clip(-axis[2], -1.0, 1.0)))
    for _ in range(ELEVATION_TRIES + 1):
        settings = {"object_position": position, "contact_elevation": elevation}
        try:
            model, planned = make_hand(_config(hand, sigma, grasp=settings))
        except GraspError as err:
            refusal = str(err)
            elevation += float(ELEVATION_STEP * np.sign(-elevation))
            continue
        direction = push_direction(model, model.plant.CreateDefaultContext(), planned, "palm")
        return settings | {"pole_height_m": float(pole[2]), "direction": direction.tolist()}
    return {"refused": refusal}


def push_direction(model, context, grasp, towards: str) -> np.ndarray:
    """The unit direction [W] the object is pushed along: from the palm to the object, or from the first finger's first joint to its fingertip."""
    if towards == "palm":
        start = model.plant.EvalBodyPoseInWorld(context, model.plant.GetBodyByName(model.description.palm_link)).translation()
        end = grasp.X_WO.translation()
    else:
        model.plant.SetPositions(context, grasp.q)
        start = model.joints[model.finger_joints[0].start].frame_on_parent().CalcPoseInWorld(context).translation()
        end = model.kinematics(np.r_[grasp.q, np.zeros(model.nv)]).contacts.p_WS[0]
    return (end - start) / np.linalg.norm(end - start)


def static_curve(hand: str, sigma: float, step: float, towards: str) -> dict:
    """σ_min [m/rad] against the push along :func:`push_direction` [m], up to the hand's reach."""
    model, grasp = make_hand(_config(hand, sigma))
    context = model.plant.CreateDefaultContext()
    rest = grasp.X_WO.translation()
    direction = push_direction(model, context, grasp, towards)
    pushes, sigmas, q = [], [], grasp.q_hand

    def reach(push: float, start: np.ndarray) -> np.ndarray | None:
        try:
            return solve_fingers(model, context, RigidTransform(grasp.X_WO.rotation(), rest + push * direction), grasp.p_OS, start, sigma)
        except GraspError:
            return None

    for push in np.arange(0.0, 0.2, step):
        found = reach(push, q)
        if found is None:  # the reach lies between the last push and this one: halve that interval until 1 µm
            low, high = push - step, push
            while high - low > 1e-6:
                middle = 0.5 * (low + high)
                found = reach(middle, q)
                if found is None:
                    high = middle
                else:
                    low, q = middle, found
                    pushes.append(float(middle))
                    sigmas.append(float(min_singular_values(model, context).min()))
            break
        q = found
        pushes.append(float(push))
        sigmas.append(float(min_singular_values(model, context).min()))
    return {"direction": direction.tolist(), "push_m": pushes, "sigma_min_m_per_rad": sigmas, "reach_m": pushes[-1] if pushes else 0.0}


def rolling_curve(hand: str, sigma: float, static: dict, workers: int) -> dict:
    """The exact inverse's runs at :data:`ROLLING_REACH` times the static reach: each one's smallest σ_min, to the first drop."""
    direction = np.array(static["direction"])
    tasks = [(hand, sigma, tuple(k * static["reach_m"] * direction), "analytic") for k in ROLLING_REACH]
    with ProcessPoolExecutor(workers) as pool:
        runs = list(pool.map(_run, tasks))
    held = runs[: next((i for i, r in enumerate(runs) if r["status"] != "ok"), len(runs))]
    return {"push_m": [r["push_m"] for r in held], "sigma_min_m_per_rad": [r["min_finger_sigma_m_per_rad"] for r in held],
            "runs": runs, "held_to_m": held[-1]["push_m"] if held else 0.0}  # fmt: skip


def _push_for(curve: dict, target: float) -> float | None:
    """The push [m] at which a curve's σ_min first falls to ``target``, interpolated; None where it never does."""
    push, sigma = np.array(curve["push_m"]), np.array(curve["sigma_min_m_per_rad"])
    below = np.flatnonzero(sigma <= target)
    if not len(below):
        return None
    k = below[0]
    if k == 0:
        return float(push[0])
    a = (sigma[k - 1] - target) / (sigma[k - 1] - sigma[k])
    return float(push[k - 1] + a * (push[k] - push[k - 1]))


def _run(task) -> dict:
    hand, sigma, push, controller, *grasp = task
    config = _config(hand, sigma, push, controller, *grasp)
    row = {"hand": hand, "controller": controller, "push_m": float(np.linalg.norm(push))}
    try:
        _, grasp = make_hand(config)
        rest = np.r_[grasp.X_WO.translation(), RollPitchYaw(grasp.X_WO.rotation()).vector()]
        # The reference given: the loop is run past the fixed-contact reach (the rolling check is the run itself).
        reference = SinusoidReference.from_config(config.trajectory, rest)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OutOfDistributionWarning)
            result = simulate(build_closed_loop(config, reference=reference))
    except CybhandError as err:
        return row | {"status": "refused", "message": str(err)}
    logs, m = result.logs, result.metrics
    t = logs["t [s]"].to_numpy()
    torque = np.abs(logs[[c for c in logs.columns if c.startswith("tau_") and c.endswith(" [N*m]")]].to_numpy())
    peak = np.abs(t - PERIOD / 4) <= PEAK_WINDOW
    return row | {"status": result.status, "message": result.message, "min_finger_sigma_m_per_rad": m["min_finger_sigma_m_per_rad"],
                  "rms_position_error_m": m["rms_position_error_m"], "max_torque_at_peak_nm": float(torque[peak].max()) if peak.any() else None,
                  "max_torque_nm": float(torque.max())}  # fmt: skip


def tip_tasks(hand: str, sigma: float) -> tuple[dict, list]:
    """The fingertip grasp of a hand (:func:`fingertip_grasp`), and the tasks of every mapper's run at each of ``TIP_PUSHES``."""
    grasp = fingertip_grasp(hand, sigma)
    if "refused" in grasp:
        return grasp, []
    settings = {k: grasp[k] for k in ("object_position", "contact_elevation")}
    direction = np.array(grasp["direction"])
    return grasp, [(hand, sigma, tuple(push * direction), controller, settings) for push in TIP_PUSHES for controller in MAPPERS]


def _mark(axis, row: dict, x: float, color: str) -> None:
    """A run's smallest σ_min [mm/rad] at x, in its mapper's marker, hollow where it dropped the object."""
    if row.get("min_finger_sigma_m_per_rad") is not None:
        axis.plot(x, 1e3 * row["min_finger_sigma_m_per_rad"], MARKERS[row["controller"]], color=color,
                  mfc=color if row["status"] == "ok" else "none", ms=7)  # fmt: skip


def figure(result: dict) -> Figure:
    """σ_min against the push for each hand (the static curve, and the loop's rolling one), and each run's smallest σ_min and
    status; beside it, the fingertip grasp's runs."""
    fig = Figure(figsize=(11.5, 4.2), dpi=120, layout="constrained")
    axis, tips = fig.subplots(1, 2, width_ratios=[1.6, 1])
    for color, (hand, curve) in zip(COLORS, result["curves"].items()):
        axis.plot(1e3 * np.array(curve["push_m"]), 1e3 * np.array(curve["sigma_min_m_per_rad"]), color=color, label=f"{hand}: static")
        rolled = result.get("rolling", {}).get(hand)
        if rolled and rolled["push_m"]:
            axis.plot(1e3 * np.array(rolled["push_m"]), 1e3 * np.array(rolled["sigma_min_m_per_rad"]), ":", color=color,
                      label=f"{hand}: rolling (the loop's)")  # fmt: skip
        for row in result["runs"]:
            if row["hand"] == hand:
                _mark(axis, row, 1e3 * row["push_m"], color)
    for controller, marker in MARKERS.items():
        axis.plot([], [], marker, color="0.3", ls="none", label=f"{controller} run (hollow: dropped)")
    away = "the first finger's base" if result.get("towards", "palm") == "finger" else "the palm"
    axis.set(xlabel=f"push away from {away} [mm]", ylabel="smallest finger singular value σ_min [mm/rad]", yscale="log")
    axis.grid(alpha=0.3, which="both")
    axis.legend(fontsize=7)
    offsets = {"analytic": -0.08, "dls": 0.0, "neural": 0.08}  # (side by side at each push)
    for color, hand in zip(COLORS, result["curves"]):
        tip = result.get("fingertip", {}).get(hand, {})
        for row in tip.get("runs", []):
            _mark(tips, row, 1e3 * row["push_m"] + offsets[row["controller"]], color)
        if tip.get("runs"):
            tips.plot([], [], "o", color=color, label=f"{hand}: object at {1e3 * tip['object_position'][2]:.1f} mm, "
                                                      f"contacts {np.degrees(tip['contact_elevation']):.0f}°")  # fmt: skip
    tips.axhline(2.0, color="0.5", ls="--", lw=1)
    tips.annotate("2 mm/rad", (1.0, 2.0), xycoords=("axes fraction", "data"), ha="right", va="bottom", fontsize=7, color="0.4")
    tips.set(xlabel="fingertip grasp: push away from the palm [mm]", ylabel="σ_min [mm/rad]", yscale="log")
    tips.grid(alpha=0.3, which="both")
    tips.legend(fontsize=7)
    tips.set_title("on the fingertips' poles (hollow: dropped)", loc="left", fontsize=9)
    return fig


def table(result: dict) -> str:
    """Markdown: per hand and target, the push, and each mapper's status, smallest σ_min, RMS error and peak torque."""
    lines = ["| hand | push [mm] | mapper | status | smallest σ_min [mm/rad] | RMS position error [µm] | largest torque at the push [N m] |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    def figure_of(value, scale: float, digits: int) -> str:
        return "–" if value is None else f"{scale * value:.{digits}f}"

    tips = [row | {"hand": f"{row['hand']} (fingertip grasp)"} for tip in result.get("fingertip", {}).values() for row in tip.get("runs", [])]
    for row in result["runs"] + tips:
        lines.append(f"| {row['hand']} | {1e3 * row['push_m']:.2f} | {row['controller']} | {row['status']} | "
                     f"{figure_of(row.get('min_finger_sigma_m_per_rad'), 1e3, 2)} | {figure_of(row.get('rms_position_error_m'), 1e6, 2)} | "
                     f"{figure_of(row.get('max_torque_at_peak_nm'), 1.0, 3)} |")  # fmt: skip
    lines += [f"| {hand} (fingertip grasp) | – | – | {tip['refused']} | | | |" for hand, tip in result.get("fingertip", {}).items() if "refused" in tip]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hand", action="append", help="a shipped hand (repeatable; default every one)")
    parser.add_argument("--sigma", type=float, default=1e-5, help="grasp.singular_sigma of every run [m/rad] (default 1e-5)")
    parser.add_argument("--step", type=float, default=0.25e-3, help="the static curve's step [m] (default 0.25 mm)")
    parser.add_argument("--towards", choices=("finger", "palm"), default="finger",
                        help="push away from the first finger's base (straightening it; default) or from the palm")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="bench-results", type=Path)
    args = parser.parse_args()
    hands = args.hand or list(shipped_hands())
    curves = {hand: static_curve(hand, args.sigma, args.step, args.towards) for hand in hands}
    rolling = {hand: rolling_curve(hand, args.sigma, curve, args.workers) for hand, curve in curves.items()}
    tasks = []
    for hand, curve in curves.items():
        direction = np.array(curve["direction"])
        pushes = {p for p in (_push_for(rolling[hand], target) for target in TARGETS) if p is not None}
        dropped = [r["push_m"] for r in rolling[hand]["runs"] if r["status"] != "ok"]
        pushes = sorted(pushes | set(dropped[:1]))  # and the first push the exact inverse does not hold: does another mapper?
        tasks += [(hand, args.sigma, tuple(push * direction), controller) for push in pushes for controller in MAPPERS]
    fingertip, per_hand = {}, {}
    for hand in hands:
        fingertip[hand], per_hand[hand] = tip_tasks(hand, args.sigma)
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(_run, tasks + [task for hand_tasks in per_hand.values() for task in hand_tasks]))
    runs, tip_rows = runs[: len(tasks)], iter(runs[len(tasks) :])
    for hand, hand_tasks in per_hand.items():
        fingertip[hand]["runs"] = [next(tip_rows) for _ in hand_tasks]
    result = {"sigma_threshold_m_per_rad": args.sigma, "towards": args.towards, "targets_m_per_rad": list(TARGETS), "curves": curves, "rolling": rolling,
              "runs": runs, "fingertip": fingertip, "environment": environment()}  # fmt: skip
    save_json(args.out / "singular.json", result)
    fig = figure(result)
    fig.savefig(args.out / "singular.png")
    print(table(result))


if __name__ == "__main__":
    main()
