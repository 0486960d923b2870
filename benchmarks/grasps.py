"""The planner's grasps on every shipped hand: their figures, a picture, and the range of objects each hand holds.

For each shipped hand, its planned grasp of its default sphere (the figures of
:class:`~cybhand_drake.grasp_planner.GraspFigures`) beside its hand-written one where it
ships one, and for spheres of ``--sizes`` millimetres and a box: whether a grasp is
planned (or why not, the planner's one-line reason), and a 5 s run of the paper
trajectory on it (ideal scenario): status, fingertips in contact, RMS position error.

Writes ``grasps.json`` and ``grasps.png`` (each hand's planned grasp drawn: object,
fingertip spheres, finger chains) into ``--out``.

    python benchmarks/grasps.py [--sizes 15,20,30,45,60,80,100,120] [--out bench-results]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from cybhand_drake.config import PAPER_AMPLITUDE, ScenarioConfig
from cybhand_drake.diagram import build_closed_loop, make_hand, make_hand_model
from cybhand_drake.errors import GraspError
from cybhand_drake.grasp_planner import evaluate_layout, grasp_layout, layout_squeeze, planned_layout, range_corners
from cybhand_drake.hands import load_hand, shipped_hands
from cybhand_drake.simulation import environment, simulate

from common import planned_description, save_json

#: Sphere diameters of the range study [mm].
SIZES_MM = (15, 20, 30, 45, 60, 80, 100, 120)
#: The box of the range study [m].
BOX = "box"


def _config(hand: str, obj: str | None = None, **extra) -> ScenarioConfig:
    grasp = {"hand": hand} if obj is None else {"hand": hand, "object": obj}
    return ScenarioConfig.from_dict({"grasp": grasp, **extra})


def figures(hand_name: str, planned_hand: str) -> dict:
    """The planned grasp's figures of a hand on its default object, and its hand-written one's where it ships one."""
    hand = make_hand_model(_config(planned_hand))
    squeeze, sigma = ScenarioConfig().grasp.squeeze_force, ScenarioConfig().grasp.singular_sigma
    layout, planned = planned_layout(hand, squeeze, sigma)
    row = {"hand": hand_name, "planned": {"layout": layout.__dict__, "figures": planned.as_dict()}}
    if load_hand(hand_name).object_position is not None:
        shipped = make_hand_model(_config(hand_name))
        context = shipped.plant.CreateDefaultContext()
        given = grasp_layout(shipped, context, ScenarioConfig().grasp)
        offsets = range_corners(PAPER_AMPLITUDE[:3])  # as the planner scores its own (planned_layout)
        held = layout_squeeze(shipped, given, ScenarioConfig().grasp)  # held with its balanced squeeze, the default
        row["given"] = {"layout": given.__dict__, "squeeze_n": held,
                        "figures": evaluate_layout(shipped, context, given, held, sigma, (), offsets)[1].as_dict()}  # fmt: skip
    return row


def holds(planned_hand: str, obj: str) -> dict:
    """Whether the hand's planner grasps an object, and a 5 s paper-trajectory run on that grasp."""
    config = _config(planned_hand, obj, simulation={"duration": 5.0})
    try:
        loop = build_closed_loop(config)
    except GraspError as err:
        return {"object": obj, "planned": False, "reason": str(err)}
    m = simulate(loop).metrics
    return {"object": obj, "planned": True, "status": m["status"], "min_active_contacts": m["min_active_contacts"],
            "fingers": loop.hand.F, "rms_position_error_m": m["rms_position_error_m"], "max_friction_ratio": m["max_friction_ratio"]}  # fmt: skip


def draw(hands: dict[str, str], path: Path) -> Path:
    """Each hand's planned grasp from above (x, y) and from the side (x, z): the object, the fingertip spheres, the finger chains."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    fig, axes = plt.subplots(2, len(hands), figsize=(4.0 * len(hands), 7.6), constrained_layout=True)
    for k, (name, planned_hand) in enumerate(hands.items()):
        hand, grasp = make_hand(_config(planned_hand))
        context = hand.plant.CreateDefaultContext()
        hand.plant.SetPositions(context, grasp.q)
        p_WO, radius = grasp.X_WO.translation(), hand.geometry.object_half_size[0]
        for row, (i, j, view) in enumerate([(0, 1, "from above"), (0, 2, "from the side")]):
            ax = axes[row, k]
            ax.add_patch(Circle((p_WO[i], p_WO[j]), radius, facecolor="0.9", edgecolor="0.4"))
            if row == 1:
                ax.axhline(p_WO[2], color="0.5", linestyle="--", linewidth=0.8)
            for f, cols in enumerate(hand.finger_joints):
                chain = np.array([hand.plant.EvalBodyPoseInWorld(context, joint.child_body()).translation() for joint in hand.joints[cols]])
                centre = grasp.X_WO.multiply(grasp.p_OS[f])
                points = np.vstack([chain, centre])
                line, = ax.plot(points[:, i], points[:, j], marker="o", markersize=3, linewidth=2, label=hand.fingers[f])
                ax.add_patch(Circle((centre[i], centre[j]), hand.geometry.tip_radius, facecolor=line.get_color(), alpha=0.45,
                                    edgecolor=line.get_color()))  # fmt: skip
            ax.set_aspect("equal")
            ax.autoscale_view()
            ax.set_xlabel(f"{'xyz'[i]} [m]", fontsize=8)
            ax.set_ylabel(f"{'xyz'[j]} [m]", fontsize=8)
            ax.tick_params(labelsize=7)
            elevations = ", ".join(f"{np.degrees(e):.1f}" for e in _elevations(hand, grasp))
            ax.set_title(f"{name}, {view}" + (f"\nelevations {elevations}° (equator dashed)" if row else ""), fontsize=9)
        axes[0, k].legend(fontsize=7, loc="best")
    fig.suptitle("Planned grasps: the contacts placed so that the squeeze's normals carry the weight", fontsize=11)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _elevations(hand, grasp) -> np.ndarray:
    """(F,) each contact's elevation above the object's equator [rad], from the grasp's fingertip centres."""
    d = grasp.p_OS / np.linalg.norm(grasp.p_OS, axis=1)[:, None]
    return np.arcsin(d[:, 2])


def table(summary: dict) -> str:
    """Markdown: each hand's planned grasp against its hand-written one."""
    lines = ["| hand | grasp | object at [mm] | elevations [°] | squeeze [N] | largest friction ratio at rest | tangential force [N] | "
             "joint-limit margin over the paper trajectory | smallest σ_min [mm/rad] | fingertips apart [mm] | normals' spread |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for row in summary["hands"]:
        for kind in ("given", "planned"):
            if kind not in row:
                continue
            layout, f = row[kind]["layout"], row[kind]["figures"]
            elevations = ", ".join(f"{math.degrees(e):.1f}" for e in layout["contact_elevation"])
            squeeze = row[kind]["squeeze_n"] if kind == "given" else summary["squeeze_n"]  # the planner's, which it balances for
            lines.append(f"| {row['hand']} | {'hand-written' if kind == 'given' else 'planned'} | {np.round(np.asarray(layout['object_position']) * 1e3, 1).tolist()} | "
                         f"{elevations} | {squeeze:.3g} | {max(f['friction_ratio']):.4f} | {max(f['tangential_force_n']):.3f} | {f['joint_margin']:.2f} | "
                         f"{min(f['sigma_min_m_per_rad']) * 1e3:.1f} | {f['tip_gap_m'] * 1e3:.1f} | {f['normal_spread']:.4f} |")  # fmt: skip
    return "\n".join(lines)


def range_table(summary: dict) -> str:
    """Markdown: per hand and object, the planned grasp's 5 s paper-trajectory run, or why no grasp is planned."""
    objects = list(dict.fromkeys(r["object"] for rows in summary["range"].values() for r in rows))
    lines = ["| hand | " + " | ".join(objects) + " |", "|---|" + "---|" * len(objects)]
    for hand, rows in summary["range"].items():
        cells = []
        for r in rows:
            if not r["planned"]:
                reason = r["reason"].split(": ", 1)[-1]
                cells.append(f"not planned ({reason.split(':')[0]})")
            elif r["status"] != "ok":
                cells.append(r["status"])
            else:
                cells.append(f"ok, {r['min_active_contacts']}/{r['fingers']}, {r['rms_position_error_m'] * 1e6:.2f} µm")
        lines.append(f"| {hand}{' (planned)' if hand in summary['planned_copies'] else ''} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(str(s) for s in SIZES_MM), help="sphere diameters [mm], comma-separated")
    parser.add_argument("--out", default="bench-results", help="folder of grasps.json and grasps.png (default bench-results)")
    args = parser.parse_args(argv)
    sizes = [float(s) for s in args.sizes.split(",")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        # The default hand ships the paper's grasp: its planned one comes from a copy of its description without it.
        hands = {name: (str(planned_description(name, Path(work) / name)) if load_hand(name).object_position is not None else name)
                 for name in shipped_hands()}  # fmt: skip
        rows = [figures(name, planned) for name, planned in hands.items()]
        spans = {}
        for name, planned in hands.items():
            spans[name] = [holds(planned, f"sphere:{size / 1e3:g}") for size in sizes] + [holds(planned, BOX)]
            print(f"grasps: {name}: " + ", ".join(f"{r['object']} {r.get('status', 'not planned')}" for r in spans[name]), file=sys.stderr)
        draw(hands, out / "grasps.png")
    planned_copies = [name for name, planned in hands.items() if planned != name]
    summary = {"hands": rows, "squeeze_n": ScenarioConfig().grasp.squeeze_force, "range": spans, "sizes_mm": sizes, "planned_copies": planned_copies, "environment": environment()}
    save_json(out / "grasps.json", summary)
    print(table(summary))
    print()
    print(range_table(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
