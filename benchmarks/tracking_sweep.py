"""Tracking figures of the closed loop over the paper's case and other sinusoids.

Prints a Markdown table (errors after the settle time) and writes it, with each
run's metrics, to bench-results/tracking_sweep.json.

    python benchmarks/tracking_sweep.py [--out bench-results]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cybhand_drake.config import GraspConfig, ScenarioConfig, TrajectoryConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.simulation import environment, simulate


def _sine(amplitude, period):
    return ScenarioConfig(trajectory=TrajectoryConfig(amplitude=amplitude, period=period))


#: name → (scenario, simulated duration [s]).
CASES = {
    "paper, analytic": (ScenarioConfig(), 5.0),
    "paper, damped least squares": (ScenarioConfig(controller="dls"), 5.0),
    "paper, 50 mm cube": (ScenarioConfig(grasp=GraspConfig(object="box")), 5.0),
    "x ±15 mm, 2 s": (_sine((0.015, 0, 0, 0, 0, 0), 2.0), 4.0),
    "z ±15 mm, 3 s": (_sine((0, 0, 0.015, 0, 0, 0), 3.0), 3.0),
    "y ±15 mm, 10 s": (_sine((0, 0.015, 0, 0, 0, 0), 10.0), 10.0),
    "roll ±0.1 rad, 2 s": (_sine((0, 0, 0, 0.1, 0, 0), 2.0), 4.0),
    "yaw ±0.1 rad, 4 s": (_sine((0, 0, 0, 0, 0, 0.1), 4.0), 4.0),
    "holding still, 5 s": (_sine((0,) * 6, 5.0), 5.0),
}


def row(name: str, m: dict) -> str:
    """One case's Markdown row: errors in µm and µrad after the settle time."""
    return (
        f"| {name} | {m['rms_position_error_m'] * 1e6:.2f} | {m['max_position_error_m'] * 1e6:.2f} | "
        f"{m['rms_orientation_error_rad'] * 1e6:.2f} | {m['min_active_contacts']} | "
        f"{m['max_friction_ratio']:.3f} | {m['max_joint_torque_Nm']:.3f} |"
    )


HEADER = ["| case | RMS pos [µm] | max pos [µm] | RMS orient [µrad] | contacts | max friction ratio | max torque [N·m] |",
          "|---|---|---|---|---|---|---|"]  # fmt: skip


def table(result: dict) -> str:
    """Markdown of a ``tracking_sweep.json``: one row per case."""
    return "\n".join(HEADER + [row(name, case["metrics"]) for name, case in result["cases"].items()])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench-results")
    args = parser.parse_args()
    results = {}
    print("\n".join(HEADER), flush=True)
    for name, (config, duration) in CASES.items():
        m = simulate(build_closed_loop(config), duration=duration).metrics
        results[name] = {"config": config.to_dict(), "duration_s": duration, "metrics": m}
        print(row(name, m), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tracking_sweep.json").write_text(json.dumps({"cases": results, "environment": environment()}, indent=2))


if __name__ == "__main__":
    main()
