"""Gains for the realistic scenario from its linearisation: a Kp × Kd map with the delay and with one period more.

For each (Kp, Kd) on the grid, with Ki = 2 Kp (the ideal gains' ratio), the shipped
realistic scenario (noise off) is linearised over its common period about the grasp
held at rest, once as shipped and once with one more control period of command
delay (the delay margin); modes slower than the analysis's ``NEUTRAL_RATE`` count as neutral. The
chosen gains are, among the pairs stable as shipped, those stable with the extra delay whose slowest mode decays fastest; when no pair
holds the extra delay, the stable pair whose slowest mode decays fastest as shipped (the margin the loop has; the pair that
merely comes closest with the extra delay can sit on the edge as shipped: with the object-state filter (1500, 150) decays at
0.002 s⁻¹ and dropped 7 of 180 grasps of the robustness study's draws, light objects on low friction).

    python benchmarks/realistic_gains.py [--kp 500,1000,1500,2000,3000] [--kd 60,100,150,200,300] [--json bench-results/realistic_gains.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings

import numpy as np

from cybhand_drake.analysis.linearize import LinearizationWarning, build_linearization_loop, linearize
from cybhand_drake.analysis.stability import analyse_stability
from cybhand_drake.scenarios import resolve_scenario

from common import save_json


def decay_rate(config) -> tuple[bool, float]:
    """(stable, rate of the slowest non-neutral mode [1/s]: negative decays) of a scenario's loop."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LinearizationWarning)
        report = analyse_stability(linearize(build_linearization_loop(config)))
    return report.stable, float(report.dominant_modes[0].rate) if report.dominant_modes else -np.inf


def gain_map(kps, kds) -> dict:
    """The stability and slowest decay rate at each (Kp, Kd), as shipped and with one more period of delay."""
    base = resolve_scenario("realistic")
    later = dataclasses.replace(base.actuation, delay_steps=base.actuation.delay_steps + 1)
    rows = []
    for kp in kps:
        for kd in kds:
            gains = dataclasses.replace(base.gains, kp=(kp,) * 6, kd=(kd,) * 6, ki=(2 * kp,) * 6)
            config = dataclasses.replace(base, gains=gains)
            stable, rate = decay_rate(config)
            stable_later, rate_later = decay_rate(dataclasses.replace(config, actuation=later))
            rows.append({"kp": kp, "kd": kd, "ki": 2 * kp, "stable": stable, "rate_per_s": rate,
                         "stable_with_extra_delay": stable_later, "rate_with_extra_delay_per_s": rate_later})  # fmt: skip
            print(json.dumps(rows[-1]), flush=True)
    stable = [r for r in rows if r["stable"]]
    robust = [r for r in stable if r["stable_with_extra_delay"]]
    if robust:
        chosen, rule = min(robust, key=lambda r: r["rate_per_s"]), "stable with one more period of delay, fastest decay"
    elif stable:
        chosen, rule = min(stable, key=lambda r: r["rate_per_s"]), "none holds one more period of delay: the fastest decay as shipped"
    else:
        chosen, rule = None, "no pair on the grid is stable"
    return {"grid": rows, "chosen": chosen, "rule": rule}


def table(result: dict) -> str:
    """Markdown of a ``realistic_gains.json``: Kp × Kd, S(table)/U(nstable) as shipped then with the extra delay, and the slowest rate [1/s]."""
    grid = result["grid"]
    kps, kds = sorted({r["kp"] for r in grid}), sorted({r["kd"] for r in grid})
    chosen = result["chosen"]
    cells = {(r["kp"], r["kd"]): r for r in grid}

    def cell(kp, kd) -> str:
        r = cells[(kp, kd)]
        text = f"{'S' if r['stable'] else 'U'}{'S' if r['stable_with_extra_delay'] else 'U'} {r['rate_per_s']:+.3g}"
        return f"**{text}**" if chosen and (chosen["kp"], chosen["kd"]) == (kp, kd) else text

    lines = ["| Kp \\ Kd [s⁻², s⁻¹] | " + " | ".join(f"{kd:g}" for kd in kds) + " |", "|" + "---|" * (len(kds) + 1)]
    lines += [f"| {kp:g} | " + " | ".join(cell(kp, kd) for kd in kds) + " |" for kp in kps]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kp", default="500,1000,1500,2000,3000")
    parser.add_argument("--kd", default="60,100,150,200,300")
    parser.add_argument("--json", default="bench-results/realistic_gains.json")
    args = parser.parse_args()
    result = gain_map([float(v) for v in args.kp.split(",")], [float(v) for v in args.kd.split(",")])
    save_json(args.json, result)
    print(f"chosen ({result['rule']}):", json.dumps(result["chosen"]))


if __name__ == "__main__":
    main()
