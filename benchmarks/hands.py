"""Every shipped hand side by side: the paper's trajectory with each mapper, the realistic scenario, the loop at rest.

For each hand of ``cybhand hands``: the ideal scenario's paper trajectory (5 s, seed 0)
with the exact inverse, damped least squares and the hand's own network; the shipped
``realistic`` scenario on the hand (as ``cybhand reproduce --hand`` runs it); and the
analytic loop linearised at rest. Prints a Markdown table; the docs' hands page shows it.

    python benchmarks/hands.py [--json bench-results/hands.json]
"""

from __future__ import annotations

import argparse
import json

from cybhand_drake.analysis.report import analyse_scenario
from cybhand_drake.config import CONTROLLERS, ScenarioConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.hands import shipped_hands
from cybhand_drake.reproduce import realistic_scenario
from cybhand_drake.simulation import simulate

from common import save_json


def run(hand: str) -> dict:
    ideal = ScenarioConfig.from_dict({"grasp": {"hand": hand}})
    row = {"hand": hand}
    for controller in CONTROLLERS:
        metrics = simulate(build_closed_loop(ScenarioConfig.from_dict({"grasp": {"hand": hand}, "controller": controller}))).metrics
        row[controller] = {k: metrics[k] for k in ("status", "rms_position_error_m", "min_active_contacts")}
    realistic = realistic_scenario(ideal)
    metrics = simulate(build_closed_loop(realistic)).metrics
    row["realistic"] = {"pose_source": realistic.sensing.object_pose_source,
                        **{k: metrics.get(k) for k in ("status", "rms_position_error_m", "identified_object_mass_kg", "min_active_contacts")}}  # fmt: skip
    summary = analyse_scenario(ideal, margins=False)
    row["linearization"] = {k: summary[k] for k in ("stable", "num_states", "num_neutral_modes", "spectral_radius_regulated")}
    print(json.dumps(row), flush=True)
    return row


def table(rows) -> str:
    def um(run):
        return f"{run['rms_position_error_m'] * 1e6:.3f}" if run["status"] == "ok" else run["status"]

    lines = ["| hand | paper trajectory, RMS [µm]: analytic, dls, network | realistic scenario: RMS, pose source, mass identified | "
             "linearised at rest: states, neutral modes, regulated spectral radius |", "|---|---|---|---|"]  # fmt: skip
    for r in rows:
        real, lin = r["realistic"], r["linearization"]
        mass = "–" if real["identified_object_mass_kg"] is None else f"{real['identified_object_mass_kg'] * 1e3:.1f} g"
        realistic = f"{real['rms_position_error_m'] * 1e3:.3f} mm, {real['pose_source']}, {mass}" if real["status"] == "ok" else real["status"]
        linearised = f"{lin['num_states']}, {lin['num_neutral_modes']}, {lin['spectral_radius_regulated']:.6f}" + ("" if lin["stable"] else " (unstable)")
        lines.append(f"| `{r['hand']}` | {', '.join(um(r[c]) for c in CONTROLLERS)} | {realistic} | {linearised} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default="bench-results/hands.json")
    args = parser.parse_args()
    rows = [run(hand) for hand in shipped_hands()]
    save_json(args.json, rows)
    print(table(rows))


if __name__ == "__main__":
    main()
