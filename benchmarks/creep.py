"""Creep of a held grasp: each contact's slip over the object against the plant's contact settings and the grasp.

The default hand holds the sphere still for ``--duration`` seconds (ideal scenario, seed
0) on its hand-written grasp (the paper's: 20° below the equator) at a fixed 2 N squeeze
(``grasp.squeeze: fixed``) and at its balanced squeeze (the default), and on its planned
grasp (:mod:`cybhand_drake.grasp_planner`), under each of Drake's discrete contact
approximations (``sap``, ``similar``, ``lagged``), stiction tolerances from 1e-4 to 1e-6
m/s and time steps of 0.5, 1 and 2 ms, and with the controller's hold term
(``gains.hold_stiffness``) at 2000 and 5000 N/m. Each run gives ``contact_slip_m`` (the largest
∫ slip speed dt of a fingertip after settling), the mean slip speed, the drift of the
friction ratio, and the slip against time. The cost of each setting is timed apart,
one configuration after another in one process: the median of ``--repeats`` 1 s runs,
per plant step and per simulated second, as a ratio to the default's.

Writes ``creep.json`` and ``creep.png`` (slip against time) into ``--out``.

    python benchmarks/creep.py [--duration 60] [--repeats 3] [--workers 2] [--out bench-results]
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.simulation import environment, simulate

from common import planned_description, save_json, spread

#: (contact approximation, stiction tolerance [m/s], time step [s], hold stiffness [N/m]) of every setting; the first is the default.
SETTINGS = [("sap", 1e-4, 1e-3, 0.0), ("sap", 1e-6, 1e-3, 0.0), ("similar", 1e-4, 1e-3, 0.0), ("similar", 1e-6, 1e-3, 0.0),
            ("lagged", 1e-4, 1e-3, 0.0), ("lagged", 1e-6, 1e-3, 0.0), ("sap", 1e-4, 5e-4, 0.0), ("sap", 1e-4, 2e-3, 0.0),
            ("sap", 1e-4, 1e-3, 2000.0), ("sap", 1e-4, 1e-3, 5000.0)]  # fmt: skip
#: The grasps: the paper's at a fixed squeeze, the paper's at its balanced squeeze (the default), the planned one.
GRASPS = ("fixed", "paper", "planned")
#: (grasp, *setting) of every run.
CASES = [(grasp, *setting) for grasp in GRASPS for setting in SETTINGS]
#: Slip against time is kept every this many seconds [s].
CURVE_STEP = 1.0


def scenario(case, duration: float, planned: Path) -> ScenarioConfig:
    grasp, approximation, tolerance, step, hold = case
    return ScenarioConfig.from_dict({
        "grasp": {"hand": str(planned) if grasp == "planned" else "cybhand", "squeeze": "fixed" if grasp == "fixed" else "balanced"},
        "plant": {"contact_approximation": approximation, "stiction_tolerance": tolerance, "time_step": step},
        "gains": {"hold_stiffness": hold},
        "trajectory": {"amplitude": [0.0] * 6},
        "simulation": {"duration": duration},
    })  # fmt: skip


def slip_curve(logs) -> tuple[list[float], list[float]]:
    """(times [s], the largest cumulative slip of a fingertip [m]) every CURVE_STEP from the start."""
    t = logs["t [s]"].to_numpy()
    speed = logs[[c for c in logs.columns if c.startswith("slip_speed_")]].to_numpy()
    slid = np.r_[np.zeros((1, speed.shape[1])), np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)[:, None], axis=0)].max(axis=1)
    at = np.arange(0.0, t[-1] + 1e-9, CURVE_STEP)
    return at.tolist(), np.interp(at, t, slid).tolist()


def creep_run(case, duration: float, planned: Path) -> dict:
    result = simulate(build_closed_loop(scenario(case, duration, planned)))
    m = result.metrics
    settled = m["sim_time_s"] - m["settle_s"]
    times, slid = slip_curve(result.logs)
    return {
        "grasp": case[0], "contact_approximation": case[1], "stiction_tolerance": case[2], "time_step": case[3], "hold_stiffness": case[4],
        "status": m["status"], "sim_time_s": m["sim_time_s"], "min_active_contacts": m["min_active_contacts"],
        "contact_slip_m": m["contact_slip_m"], "mean_slip_speed_m_per_s": (m["contact_slip_m"] or 0.0) / settled if settled > 0 else None,
        "friction_ratio_drift": m["friction_ratio_drift"], "max_friction_ratio": m["max_friction_ratio"],
        "rms_position_error_m": m["rms_position_error_m"], "curve_t_s": times, "curve_slip_m": slid,
    }  # fmt: skip


def step_cost(case, repeats: int, planned: Path) -> dict:
    """Wall time of a plant step [µs]: the median of ``repeats`` 1 s runs held still."""
    config = scenario(case, 1.0, planned)
    steps = 1.0 / case[3]
    samples = []
    for _ in range(repeats + 1):  # the first warms the compiled kernels and caches
        loop = build_closed_loop(config)
        start = time.perf_counter()
        simulate(loop)
        samples.append((time.perf_counter() - start) / steps * 1e6)
    return spread(samples[1:])


def _label(run: dict) -> str:
    hold = f", hold {run['hold_stiffness']:g} N/m" if run["hold_stiffness"] else ""
    return f"{run['contact_approximation']}, {run['stiction_tolerance']:.0e} m/s, {run['time_step'] * 1e3:g} ms{hold}"


def table(summary: dict) -> str:
    """Markdown of a ``creep.json``: a row per setting, the three grasps side by side."""
    runs = {(r["grasp"], r["contact_approximation"], r["stiction_tolerance"], r["time_step"], r["hold_stiffness"]): r for r in summary["runs"]}
    lines = [f"| contact approximation, stiction tolerance, time step, hold term | wall time per simulated second (× default) | "
             f"slip in {summary['duration_s']:g} s: paper grasp, 2 N fixed | paper grasp, balanced | planned grasp | "
             "friction ratio drift: 2 N fixed | balanced | planned | status |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    def per_second(cost):  # [ms of wall time per s simulated]
        return cost["us_per_step"]["median"] / cost["time_step"] * 1e-3

    default = per_second(summary["costs"][0])
    for cost in summary["costs"]:
        key = (cost["contact_approximation"], cost["stiction_tolerance"], cost["time_step"], cost["hold_stiffness"])
        fixed, paper, ours = (runs[(grasp, *key)] for grasp in GRASPS)

        def slip(r):
            return "–" if r["contact_slip_m"] is None else f"{r['contact_slip_m'] * 1e3:.4g} mm"

        def drift(r):
            return "–" if r["friction_ratio_drift"] is None else f"{r['friction_ratio_drift']:.3f}"

        lines.append(f"| {_label(paper)} | {per_second(cost):.0f} ms ({per_second(cost) / default:.2f}×) | "
                     f"{slip(fixed)} | {slip(paper)} | {slip(ours)} | {drift(fixed)} | {drift(paper)} | {drift(ours)} | "
                     f"{', '.join(r['status'] for r in (fixed, paper, ours))} |")  # fmt: skip
    return "\n".join(lines)


def figure(summary: dict, path: Path) -> Path:
    """Slip against time of every run: the paper grasp at a fixed squeeze in colour, balanced and planned in grey (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    fixed = [run for run in summary["runs"] if run["grasp"] == "fixed"]
    colours = plt.get_cmap("tab10")
    for k, run in enumerate(fixed):
        ax.plot(run["curve_t_s"], np.maximum(np.asarray(run["curve_slip_m"]), 1e-9) * 1e3, label=f"paper grasp, 2 N fixed: {_label(run)}",
                color=colours(k if k < 7 else k + 1), linewidth=1.6)  # fmt: skip  (tab10's 8th colour is grey)
    for grasp, style, label in (("paper", "--", "paper grasp, balanced squeeze"), ("planned", ":", "planned grasp")):
        for k, run in enumerate(r for r in summary["runs"] if r["grasp"] == grasp):
            ax.plot(run["curve_t_s"], np.maximum(np.asarray(run["curve_slip_m"]), 1e-9) * 1e3, color="0.45" if grasp == "paper" else "0.65",
                    linewidth=1.0, linestyle=style, label=f"{label}, every setting (below 1 nm drawn at 1 nm)" if k == 0 else None)  # fmt: skip
    ax.axhline(1.0, color="k", linestyle="--", linewidth=1, label="1 mm")
    ax.set_yscale("log")
    ax.set_xlabel("time held still [s]")
    ax.set_ylabel("largest slip of a fingertip [mm]")
    ax.set_title("The default hand held still: the paper's grasp (20° below the equator) creeps at a fixed 2 N squeeze, "
                 "not at its balanced one, nor on the planned grasp", fontsize=9)  # fmt: skip
    ax.legend(fontsize=7, ncol=2, loc="center right")
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time held still [s] (default 60)")
    parser.add_argument("--repeats", type=int, default=3, help="timed 1 s runs per setting (default 3)")
    parser.add_argument("--workers", type=int, default=2, help="processes for the creep runs (default 2)")
    parser.add_argument("--out", default="bench-results", help="folder of creep.json and creep.png (default bench-results)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        planned = planned_description("cybhand", Path(work) / "cybhand_planned")
        with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            runs = list(pool.map(creep_run, CASES, [args.duration] * len(CASES), [planned] * len(CASES)))
        for run in runs:
            print(f"creep: {run['grasp']:8s} {_label(run):28s} slip {run['contact_slip_m'] * 1e3:.4g} mm, drift {run['friction_ratio_drift']}", file=sys.stderr)
        costs = [{"contact_approximation": a, "stiction_tolerance": s, "time_step": h, "hold_stiffness": k,
                  "us_per_step": step_cost(("paper", a, s, h, k), args.repeats, planned)} for a, s, h, k in SETTINGS]  # fmt: skip
    summary = {"duration_s": args.duration, "runs": runs, "costs": costs, "environment": environment()}
    save_json(out / "creep.json", summary)
    figure(summary, out / "creep.png")
    print(table(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
