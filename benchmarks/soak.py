"""Long runs: the grasp holds, the error does not grow, resident memory stays flat.

For each scenario named (default: ``ideal`` and ``realistic``; a name that is neither
shipped nor a file is skipped with a message), two runs of ``--duration`` seconds:
holding still, and the scenario's trajectory slowed to ``--period``. Each run must

- hold the grasp: status ``ok``, no drop, at least ``min_contacts`` fingertips throughout;
- not drift: the RMS position error over the last window is at most
  ``ERROR_GROWTH`` × that over the first window after ``settle_s``, plus
  ``ERROR_FLOOR`` (windows of 10 s, or whole periods of the trajectory, so both
  windows see the same phases of the motion);
- not leak: resident memory, sampled every second of simulated time once the first
  ``WARM_UP_S`` have passed (compiled kernels loaded, caches filled), grows by at
  most ``MEMORY_GROWTH`` over its value at the end of the warm-up. The logs held in
  memory (some 8 MB per simulated minute at the 5 ms log period) count in that growth.

Writes ``soak.json`` into ``--out`` and exits with status 1 when a check fails.

    python benchmarks/soak.py [--scenario ideal --scenario realistic] [--duration 60] [--period 20] [--out bench-results]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
import psutil

from cybhand_drake.atomic import write_json
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.errors import ConfigError
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.simulation import environment, rms, simulate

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
    result = simulate(loop, duration=duration, progress=sample)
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
        "max_friction_ratio": result.metrics["max_friction_ratio"],
        "error_window_s": window,
        "rms_position_error_first_window_m": first,
        "rms_position_error_last_window_m": last,
        "error_growth": last / first if first > 0 else None,
        "rss_after_warm_up_MB": warm / 2**20,
        "rss_end_MB": rss[-1] / 2**20 if len(rss) else None,
        "rss_peak_MB": rss.max() / 2**20 if len(rss) else None,
        "memory_growth": float(rss.max() / warm - 1) if len(rss) else None,
        "memory_samples": len(rss),
    }
    checks = {
        "grasp_holds": result.status == "ok" and figures["min_active_contacts"] >= config.simulation.min_contacts,
        "error_does_not_grow": bool(last <= ERROR_GROWTH * first + ERROR_FLOOR),
        "memory_flat": figures["memory_growth"] is not None and figures["memory_growth"] <= MEMORY_GROWTH,
    }
    return {"figures": figures, "checks": checks, "passed": all(checks.values())}


def cases(name: str, duration: float, period: float) -> dict:
    """The two long runs of a scenario: holding still, and its trajectory slowed to ``period`` [s]."""
    base = resolve_scenario(name)
    simulation = dataclasses.replace(base.simulation, duration=duration)
    hold = dataclasses.replace(base.trajectory, amplitude=(0.0,) * 6)
    slow = dataclasses.replace(base.trajectory, period=period)
    return {
        "hold": (dataclasses.replace(base, trajectory=hold, simulation=simulation), None),
        f"slow trajectory, period {period:g} s": (dataclasses.replace(base, trajectory=slow, simulation=simulation), period),
    }


def table(summary: dict) -> str:
    """Markdown of a ``soak.json``: one row per scenario and run."""
    lines = [f"| {summary['duration_s']:g} s | status, contacts | RMS position error, first window → last | resident memory after warm-up → peak | growth (bound {summary['bounds']['memory_growth']:.0%}) | wall | checks |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, runs in summary["scenarios"].items():
        for case, outcome in runs.items():
            f = outcome["figures"]
            failed = [k for k, ok in outcome["checks"].items() if not ok]
            lines.append(f"| `{name}`, {case} | {f['status']}, {f['min_active_contacts']} | "
                         f"{f['rms_position_error_first_window_m'] * 1e6:.3g} µm → {f['rms_position_error_last_window_m'] * 1e6:.3g} µm | "
                         f"{f['rss_after_warm_up_MB']:.1f} → {f['rss_peak_MB']:.1f} MB | {f['memory_growth'] * 100:+.1f} % | "
                         f"{f['wall_time_s']:.0f} s | {'pass' if not failed else '**fail**: ' + ', '.join(failed)} |")  # fmt: skip
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", help="a shipped scenario or a file (repeatable; default ideal and realistic)")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time of each run [s] (default 60)")
    parser.add_argument("--period", type=float, default=20.0, help="period of the slow trajectory [s] (default 20)")
    parser.add_argument("--out", default="bench-results", help="folder of soak.json (default bench-results)")
    args = parser.parse_args(argv)
    results, skipped = {}, {}
    for name in args.scenario or ["ideal", "realistic"]:
        try:
            runs = cases(name, args.duration, args.period)
        except ConfigError as err:
            print(f"soak: skipping scenario {name!r}: {err}", file=sys.stderr)
            skipped[name] = str(err)
            continue
        for case, (config, period) in runs.items():
            print(f"soak: {name}, {case}, {args.duration:g} s ...", file=sys.stderr, flush=True)
            outcome = results.setdefault(name, {})[case] = soak(config, args.duration, period)
            f = outcome["figures"]
            print(
                f"  {f['status']}, contacts ≥ {f['min_active_contacts']}; RMS position error "
                f"{f['rms_position_error_first_window_m'] * 1e6:.4f} µm (first {f['error_window_s']:g} s) → "
                f"{f['rms_position_error_last_window_m'] * 1e6:.4f} µm (last); resident memory "
                f"{f['rss_after_warm_up_MB']:.1f} → peak {f['rss_peak_MB']:.1f} MB ({f['memory_growth'] * 100:+.2f} %); "
                f"{f['wall_time_s']:.0f} s wall; {'pass' if outcome['passed'] else 'FAIL: ' + str(outcome['checks'])}",
                file=sys.stderr,
                flush=True,
            )
    bounds = {"error_growth": ERROR_GROWTH, "error_floor_m": ERROR_FLOOR, "memory_growth": MEMORY_GROWTH, "warm_up_s": WARM_UP_S}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"bounds": bounds, "duration_s": args.duration, "period_s": args.period, "scenarios": results,
               "skipped": skipped, "environment": environment()}  # fmt: skip
    write_json(out / "soak.json", summary)
    passed = all(o["passed"] for runs in results.values() for o in runs.values())
    print(f"soak: {'all checks pass' if passed else 'a check FAILED'}; {out / 'soak.json'}", file=sys.stderr)
    return 0 if passed and results else 1


if __name__ == "__main__":
    sys.exit(main())
