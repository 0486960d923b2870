"""cybhand reproduce --quick: every file of the experiment, and a report that quotes them."""

import json
import re

import pandas as pd
import pytest

from cybhand_drake.cli import main
from cybhand_drake.scenarios import resolve_scenario

RUNS = ("analytic", "neural", "neural_paper")
FILES = [
    "config.json",
    "environment.json",
    "timings.json",
    "report.md",
    "replay.html",
    "patterns/train.npz",
    "patterns/held_out.npz",
    "figures/fig3a_patterns.png",
    "figures/fig3b_error_histogram.png",
    "figures/fig3cd_predictions.png",
    "figures/learning_curves.png",
    "figures/position_error_comparison.png",
    *[f"networks/{n}/{f}" for n in ("default", "paper") for f in ("network.npz", "history.csv", "evaluation.json")],
    *[
        f"runs/{r}/{f}"
        for r in RUNS
        for f in (
            "logs.csv", "logs.parquet", "metrics.json", "config.yaml", "environment.json",
            "fig4a_joint_displacements.png", "fig4b_object_error.png", "fig4c_joint_torques.png",
            "fig4d_object_velocity.png", "friction_cones.png",
        )
    ],  # fmt: skip
    *[f"linearization/{n}/{f}" for n in ("analytic", "neural") for f in ("summary.json", "linear_model.npz", "eigenvalues.png", "bode.png")],
    "linearization/analytic/stability_map.png",
    "calibration.json", "calibration.md", "calibration.png", "calibration/calibration_3s.yaml",
    "calibration/collect/sensors.parquet", "calibration/collect/truth.parquet",
]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--quiet", "--workers", "1", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_reproduce_writes_every_file(quick_run):
    missing = [f for f in FILES if not (quick_run / f).is_file() or (quick_run / f).stat().st_size == 0]
    assert not missing
    config = json.loads((quick_run / "config.json").read_text())
    assert config["quick"] is True and config["seed"] == 0
    assert "drake" in json.loads((quick_run / "environment.json").read_text())["packages"]
    assert "<script" in (quick_run / "replay.html").read_text()


@pytest.mark.slow
def test_report_quotes_the_runs_metrics_files(quick_run):
    report = (quick_run / "report.md").read_text()
    rows = {}
    for line in report.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("|") and cells[0] in RUNS and len(cells) == 9:  # the tracking table
            rows[cells[0]] = cells
    assert set(rows) == set(RUNS)
    for run in RUNS:
        metrics = json.loads((quick_run / "runs" / run / "metrics.json").read_text())
        status, rms_um, max_um = rows[run][1], float(rows[run][2]), float(rows[run][3])
        assert status == metrics["status"]
        assert rms_um == pytest.approx(metrics["rms_position_error_m"] * 1e6, rel=5e-3)
        assert max_um == pytest.approx(metrics["max_position_error_m"] * 1e6, rel=5e-3)
        assert int(rows[run][5]) == metrics["min_active_contacts"]
    for name in ("default", "paper"):
        evaluation = json.loads((quick_run / "networks" / name / "evaluation.json").read_text())
        quoted = re.search(rf"^\| {name} \|.*?\| ([0-9.]+) % \|", report, re.M)
        assert float(quoted.group(1)) == pytest.approx(100 * evaluation["held_out"]["relative_error"], abs=0.006)
    # The calibration's side-by-side: the camera-lost row of the paper's trajectory, from calibration.json.
    calibration = json.loads((quick_run / "calibration.json").read_text())
    runs = {r["model"]: r for r in calibration["runs"] if r["scenario"] == "camera lost at 1 s" and r["trajectory"] == "paper"}
    quoted = re.search(r"^\| camera lost at 1 s: .*\n\|---.*\n\| paper \| (.*) \|$", report, re.M).group(1).split(" | ")
    for cell, model in zip(quoted, ("SDF (nominal)", "network from the model", "calibrated, 3 s")):
        rms_mm = float(cell.split(" / ")[0])
        assert rms_mm == pytest.approx(runs[model]["rms_position_error_m"] * 1e3, abs=6e-4)
    logs = pd.read_csv(quick_run / "runs/neural/logs.csv")
    assert logs["t [s]"].iloc[-1] == pytest.approx(json.loads((quick_run / "config.json").read_text())["scenario"]["simulation"]["duration"], abs=0.01)


def test_the_experiment_on_another_hand_is_made_for_it_and_its_realistic_runs_are_the_shipped_ones():
    from cybhand_drake.reproduce import experiment, realistic_scenario

    shipped = resolve_scenario("realistic")
    for hand in ("cybhand", "allegro", "three_finger"):
        _, _, scenario = experiment(3, quick=True, hand=hand)
        assert scenario.grasp.hand == hand and scenario.seed == 3
        realistic = realistic_scenario(scenario)
        assert realistic.grasp.hand == hand and realistic.seed == 3 and realistic.simulation == scenario.simulation
        assert realistic.sensing == shipped.sensing and realistic.sensing.object_pose_source == "filter"
