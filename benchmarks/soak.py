"""Long runs: the grasp holds without creeping, the error does not grow, resident memory stays flat.

For each shipped hand (``--hand``, repeatable; default every one) on its default grasp
(the hand description's, or planned where it gives none) and each scenario
(``--scenario``, repeatable; default ``ideal`` and ``realistic``; a name that is
neither shipped nor a file is skipped with a message), a run holding still for
``--duration`` seconds (default 600), and with ``--period`` also the scenario's
trajectory slowed to that period. Each run is a process of its own, its logs streamed
to disk (:func:`~cybhand_drake.simulation.simulate`'s ``stream``), and must

- hold the grasp: status ``ok``, every fingertip pressing throughout;
- not creep: ``contact_slip_m`` (the largest distance a contact slid over the object
  after settling) at most ``MAX_SLIP``, and ``friction_ratio_drift`` at most
  ``MAX_DRIFT`` unless the mean friction ratio of the last tenth stays below
  ``NEGLIGIBLE_RATIO`` (a balanced grasp's ratio is some 10⁻⁴, and a ratio of two such
  numbers says nothing of a drift towards the friction cone);
- not drift: the RMS position error over the last window is at most
  ``ERROR_GROWTH`` × that over the first window after ``settle_s``, plus
  ``ERROR_FLOOR`` (windows of 10 s, or whole periods of the trajectory, so both
  windows see the same phases of the motion);
- not leak: resident memory, sampled every second of simulated time once the first
  ``WARM_UP_S`` have passed (compiled kernels loaded, caches filled), is at the end of
  the run within ``MEMORY_GROWTH`` of its value at the end of the warm-up, and its peak
  is reported.

Writes ``soak.json`` into ``--out`` and exits with status 1 when a check fails.

    python benchmarks/soak.py [--hand cybhand] [--scenario ideal --scenario realistic] [--duration 600] [--period 20] [--planned] [--hold 2000] [--out bench-results]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import psutil

from cybhand_drake.atomic import write_json
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.errors import ConfigError
from cybhand_drake.hands import load_hand, shipped_hands
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.metrics import rms
from cybhand_drake.simulation import environment, simulate

from common import planned_description

#: The largest distance a contact may slide over the object after settling [m].
MAX_SLIP = 1e-3
#: The largest friction_ratio_drift (the friction ratio's last tenth over its first).
MAX_DRIFT = 1.1
#: A mean friction ratio below this in the last tenth is no drift towards the cone, whatever the drift's ratio [-].
NEGLIGIBLE_RATIO = 0.05
#: The last window's RMS position error may be at most this many times the first's ...
ERROR_GROWTH = 1.2
#: ... plus this [m] (the error holding still is some 10 nm; below this it is noise).
ERROR_FLOOR = 2e-9
#: Resident memory may grow by at most this share after the warm-up.
MEMORY_GROWTH = 0.05
#: Simulated time before memory is sampled [s].
WARM_UP_S = 10.0
#: Length of the error windows [s] (rounded up to whole periods of a moving trajectory).
WINDOW_S = 10.0


def _window(period: float | None) -> float:
    """Error window [s]: WINDOW_S, or the whole periods of the trajectory that cover it."""
    return WINDOW_S if period is None else period * math.ceil(WINDOW_S / period)


def soak(config, duration: float, period: float | None) -> dict:
    """One long run of ``config``, its figures and checks (see the module docstring)."""
    settle, window = config.simulation.settle_s, _window(period)
    if duration < settle + 2 * window + WARM_UP_S:
        raise SystemExit(f"soak: {duration:g} s is too short for two {window:g} s error windows after {settle:g} s of settling "
                         f"and {WARM_UP_S:g} s of warm-up")
    loop = build_closed_loop(config)
    process = psutil.Process()
    memory = []  # (t [s], resident memory [B])
    next_sample = [WARM_UP_S]

    def sample(t, end):
        if t >= next_sample[0] - 1e-9:
            memory.append((t, process.memory_info().rss))
            next_sample[0] += 1.0

    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        result = simulate(loop, duration=duration, progress=sample, stream=Path(work) / "logs.parquet")
    wall = time.perf_counter() - start
    t = result.logs["t [s]"].to_numpy()
    error = result.logs["position_error [m]"].to_numpy()
    first = rms(error[(t >= settle) & (t < settle + window)])
    last = rms(error[t > t[-1] - window])
    rss = np.array([m for _, m in memory], float)
    warm = rss[0] if len(rss) else float("nan")
    figures = {
        "status": result.status,
        "message": result.message,
        "sim_time_s": float(t[-1]),
        "wall_time_s": wall,
        "min_active_contacts": result.metrics["min_active_contacts"],
        "fingers": loop.hand.F,
        "max_friction_ratio": result.metrics["max_friction_ratio"],
        "contact_slip_m": result.metrics["contact_slip_m"],
        "contact_walk_m": result.metrics["contact_walk_m"],
        "friction_ratio_drift": result.metrics["friction_ratio_drift"],
        "friction_ratio_last_tenth": _last_tenth_ratio(result.logs, settle),
        "error_window_s": window,
        "rms_position_error_first_window_m": first,
        "rms_position_error_last_window_m": last,
        "error_growth": last / first if first > 0 else None,
        "rss_after_warm_up_MB": warm / 2**20,
        "rss_end_MB": rss[-1] / 2**20 if len(rss) else None,
        "rss_peak_MB": rss.max() / 2**20 if len(rss) else None,
        "memory_growth": float(rss[-1] / warm - 1) if len(rss) else None,
        "memory_peak_growth": float(rss.max() / warm - 1) if len(rss) else None,
        "memory_samples": len(rss),
    }
    checks = {
        "grasp_holds": result.status == "ok" and figures["min_active_contacts"] == loop.hand.F,
        "no_creep": (figures["contact_slip_m"] is not None and figures["contact_slip_m"] <= MAX_SLIP
                     and figures["friction_ratio_drift"] is not None
                     and (figures["friction_ratio_drift"] <= MAX_DRIFT or figures["friction_ratio_last_tenth"] < NEGLIGIBLE_RATIO)),
        "error_does_not_grow": bool(last <= ERROR_GROWTH * first + ERROR_FLOOR),
        "memory_flat": figures["memory_growth"] is not None and figures["memory_growth"] <= MEMORY_GROWTH,
    }
    return {"figures": figures, "checks": checks, "passed": all(checks.values())}


def _last_tenth_ratio(logs, settle: float) -> float | None:
    """Mean friction ratio of the pressing fingertips over the last tenth of the time after ``settle`` [-]."""
    t = logs["t [s]"].to_numpy()
    ratio = logs[[c for c in logs.columns if c.startswith("friction_ratio_")]].to_numpy()[t >= t[-1] - 0.1 * (t[-1] - settle)]
    return float(np.nanmean(ratio)) if np.any(np.isfinite(ratio)) else None


def cases(name: str, hand: str, duration: float, period: float | None, hold: float | None = None) -> dict:
    """The long runs of a scenario on a hand: holding still, and with ``period`` its trajectory slowed to it [s].

    ``hold``: the hold term's stiffness ``gains.hold_stiffness`` [N/m] (default: the scenario's).
    """
    base = resolve_scenario(name)
    gains = base.gains if hold is None else dataclasses.replace(base.gains, hold_stiffness=hold)
    base = dataclasses.replace(base, grasp=dataclasses.replace(base.grasp, hand=hand), gains=gains,
                               simulation=dataclasses.replace(base.simulation, duration=duration))  # fmt: skip
    runs = {"hold": (dataclasses.replace(base, trajectory=dataclasses.replace(base.trajectory, amplitude=(0.0,) * 6)), None)}
    if period is not None:
        runs[f"slow trajectory, period {period:g} s"] = (dataclasses.replace(base, trajectory=dataclasses.replace(base.trajectory, period=period)), period)
    return runs


def table(summary: dict) -> str:
    """Markdown of a ``soak.json``: one row per hand, scenario and run."""
    lines = [f"| {summary['duration_s']:g} s | status, contacts | slip after settling (net walk) | friction ratio drift | RMS position error, first window → last | "
             f"resident memory after warm-up → end (peak) | growth (bound {summary['bounds']['memory_growth']:.0%}) | wall | checks |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, runs in summary["scenarios"].items():
        for case, outcome in runs.items():
            f = outcome["figures"]
            failed = [k for k, ok in outcome["checks"].items() if not ok]
            slip = "–" if f["contact_slip_m"] is None else f"{f['contact_slip_m'] * 1e3:.3g} mm"
            if f.get("contact_walk_m") is not None:
                slip += f" ({f['contact_walk_m'] * 1e3:.3g} mm)"
            drift = "–" if f["friction_ratio_drift"] is None else f"{f['friction_ratio_drift']:.3f} (last tenth {f['friction_ratio_last_tenth']:.2g})"
            lines.append(f"| `{name}`, {case} | {f['status']}, {f['min_active_contacts']} of {f['fingers']} | {slip} | {drift} | "
                         f"{f['rms_position_error_first_window_m'] * 1e6:.3g} µm → {f['rms_position_error_last_window_m'] * 1e6:.3g} µm | "
                         f"{f['rss_after_warm_up_MB']:.1f} → {f['rss_end_MB']:.1f} ({f['rss_peak_MB']:.1f}) MB | {f['memory_growth'] * 100:+.1f} % | "
                         f"{f['wall_time_s']:.0f} s | {'pass' if not failed else '**fail**: ' + ', '.join(failed)} |")  # fmt: skip
    return "\n".join(lines)


def _run(name: str, case: str, config, duration: float, period: float | None) -> tuple[str, str, dict]:
    """One run in a process of its own (its memory is its own)."""
    return name, case, soak(config, duration, period)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hand", action="append", help="a shipped hand or a hand.yaml (repeatable; default every shipped hand)")
    parser.add_argument("--scenario", action="append", help="a shipped scenario or a file (repeatable; default ideal and realistic)")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated time of each run [s] (default 600)")
    parser.add_argument("--period", type=float, help="also run the trajectory slowed to this period [s] (default: holding still only)")
    parser.add_argument("--planned", action="store_true", help="also run each hand that ships grasp values on its planned grasp")
    parser.add_argument("--hold", type=float, help="the hold term's stiffness gains.hold_stiffness [N/m] (default: the scenario's, off)")
    parser.add_argument("--workers", type=int, default=2, help="runs at a time, each in its own process (default 2)")
    parser.add_argument("--out", default="bench-results", help="folder of soak.json (default bench-results)")
    args = parser.parse_args(argv)
    jobs, skipped = [], {}
    with tempfile.TemporaryDirectory() as work:  # the planned hands' copies, read by the runs
        hands = {hand: hand for hand in args.hand or list(shipped_hands())}
        if args.planned:  # a copy of each description that gives grasp values, without them
            hands.update({f"{hand} (planned)": str(planned_description(hand, Path(work) / hand)) for hand in list(hands)
                          if hand in shipped_hands() and load_hand(hand).object_position is not None})  # fmt: skip
        for label, hand in hands.items():
            for scenario in args.scenario or ["ideal", "realistic"]:
                name = f"{scenario} on {label}" + ("" if args.hold is None else f", hold {args.hold:g} N/m")
                try:
                    runs = cases(scenario, hand, args.duration, args.period, args.hold)
                except ConfigError as err:
                    print(f"soak: skipping scenario {scenario!r}: {err}", file=sys.stderr)
                    skipped[scenario] = str(err)
                    continue
                jobs += [(name, case, config, args.duration, period) for case, (config, period) in runs.items()]
        results = {}
        with ProcessPoolExecutor(max(1, args.workers), mp_context=multiprocessing.get_context("spawn"), max_tasks_per_child=1) as pool:
            for name, case, outcome in pool.map(_run, *zip(*jobs)) if jobs else []:
                results.setdefault(name, {})[case] = outcome
                f = outcome["figures"]
                print(f"soak: {name}, {case}: {f['status']}, {f['min_active_contacts']} of {f['fingers']} in contact; slip "
                      f"{(f['contact_slip_m'] or 0) * 1e3:.3f} mm (walk {(f['contact_walk_m'] or 0) * 1e3:.3f} mm), friction ratio drift {f['friction_ratio_drift']}; resident memory "
                      f"{f['rss_after_warm_up_MB']:.1f} → {f['rss_end_MB']:.1f} MB ({f['memory_growth'] * 100:+.2f} %); "
                      f"{f['wall_time_s']:.0f} s wall; {'pass' if outcome['passed'] else 'FAIL: ' + str(outcome['checks'])}",
                      file=sys.stderr, flush=True)  # fmt: skip
    bounds = {"error_growth": ERROR_GROWTH, "error_floor_m": ERROR_FLOOR, "memory_growth": MEMORY_GROWTH, "warm_up_s": WARM_UP_S,
              "max_slip_m": MAX_SLIP, "max_friction_ratio_drift": MAX_DRIFT, "negligible_friction_ratio": NEGLIGIBLE_RATIO}  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"bounds": bounds, "duration_s": args.duration, "period_s": args.period, "hold_stiffness": args.hold, "scenarios": results,
               "skipped": skipped, "environment": environment()}  # fmt: skip
    write_json(out / "soak.json", summary)
    passed = all(o["passed"] for runs in results.values() for o in runs.values())
    print(f"soak: {'all checks pass' if passed else 'a check FAILED'}; {out / 'soak.json'}", file=sys.stderr)
    return 0 if passed and results else 1


if __name__ == "__main__":
    sys.exit(main())
