"""What the controller believes of the object, source by source: the realistic hand with each object-pose source.

Runs the shipped ``realistic`` scenario (seed 0, the paper's trajectory, its duration)
with ``sensing.object_pose_source`` set to each source, the filter with and without
the load identification, then held still and with the camera lost from 1 s on (15 s),
and prints a Markdown table of the tracking error (the true pose against the
reference) beside the estimate's error (the pose the controller read against the true
one), both after ``settle_s``, with the filter's consistency and identified load.

    python benchmarks/pose_sources.py [--json bench-results/pose_sources.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from cybhand_drake.config import FaultConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.simulation import simulate

from common import mm, save_json

#: (row label, sensing changes, trajectory amplitude (None: the scenario's), faults, duration [s] (None: the scenario's)).
CASES = (
    ("true pose", {"object_pose_source": "true", "identify_object": False}, None, (), None),
    ("camera fused with the fingertips' integral", {"object_pose_source": "camera", "identify_object": False}, None, (), None),
    ("fingertips' integral alone", {"object_pose_source": "fingertips", "identify_object": False}, None, (), None),
    ("filter, model's load", {"object_pose_source": "filter", "identify_object": False}, None, (), None),
    ("filter, load identified (shipped)", {}, None, (), None),
    ("filter, load identified, held still", {}, (0.0,) * 6, (), None),
    ("camera fused, camera lost from 1 s (15 s)", {"object_pose_source": "camera", "identify_object": False}, None,
     (FaultConfig(kind="camera_dropout", start=1.0),), 15.0),
    ("filter, load identified, camera lost from 1 s (15 s)", {}, None, (FaultConfig(kind="camera_dropout", start=1.0),), 15.0),
)  # fmt: skip


def run(label, sensing, amplitude, faults, duration) -> dict:
    base = resolve_scenario("realistic")
    config = dataclasses.replace(
        base,
        sensing=dataclasses.replace(base.sensing, **sensing),
        trajectory=base.trajectory if amplitude is None else dataclasses.replace(base.trajectory, amplitude=amplitude),
        faults=faults,
        simulation=base.simulation if duration is None else dataclasses.replace(base.simulation, duration=duration),
    )
    result = simulate(build_closed_loop(config))
    logs, m = result.logs, result.metrics
    row = {"case": label, **{k: m.get(k) for k in ("status", "rms_position_error_m", "max_position_error_m",
           "rms_orientation_error_rad", "pose_estimate_rms_error_m", "estimate_consistency", "identified_object_mass_kg",
           "identified_object_com_m", "min_active_contacts")}}  # fmt: skip
    if faults:  # is the error growing once the camera is gone? The last 5 s against the 5 s after the loss.
        t, e = logs["t [s]"].to_numpy(), logs["position_error [m]"].to_numpy()
        early, late = e[(t >= 1.0) & (t < 6.0)], e[t >= t[-1] - 5.0]
        row["late_over_early_rms"] = float(((late**2).mean() / (early**2).mean()) ** 0.5)
    print(json.dumps(row), flush=True)
    return row


def table(rows) -> str:
    lines = ["| case | status | tracking RMS | max | estimate RMS | consistency | identified mass | identified c_O [mm] |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        com = "–" if r["identified_object_com_m"] is None else ", ".join(f"{c * 1e3:.1f}" for c in r["identified_object_com_m"])
        mass = "–" if r["identified_object_mass_kg"] is None else f"{r['identified_object_mass_kg'] * 1e3:.1f} g"
        consistency = "–" if r["estimate_consistency"] is None else f"{r['estimate_consistency']:.2f}"
        growth = f" (last 5 s / first 5 s after the loss: {r['late_over_early_rms']:.2f})" if "late_over_early_rms" in r else ""
        lines.append(f"| {r['case']}{growth} | {r['status']} | {mm(r['rms_position_error_m'])} | {mm(r['max_position_error_m'])} | "
                     f"{mm(r['pose_estimate_rms_error_m'])} | {consistency} | {mass} | {com} |")  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default="bench-results/pose_sources.json")
    args = parser.parse_args()
    rows = [run(*case) for case in CASES]
    save_json(args.json, rows)
    print(table(rows))


if __name__ == "__main__":
    main()
