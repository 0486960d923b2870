"""The soak benchmark's set-up: its two runs per scenario, its windows, and an unknown scenario skipped."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
soak = pytest.importorskip("soak")


def test_two_runs_per_scenario_holding_still_and_slow():
    runs = soak.cases("ideal", 60.0, 20.0)
    (hold, none), (slow, period) = runs.values()
    assert hold.trajectory.amplitude == (0.0,) * 6 and none is None and hold.simulation.duration == 60.0
    assert slow.trajectory.period == period == 20.0 and slow.trajectory.amplitude != (0.0,) * 6


def test_error_windows_cover_whole_periods():
    assert soak._window(None) == 10.0 and soak._window(20.0) == 20.0 and soak._window(3.0) == 12.0


def test_an_unknown_scenario_is_skipped_with_a_message(tmp_path, capsys):
    assert soak.main(["--scenario", "no-such-scenario", "--out", str(tmp_path)]) == 1  # nothing ran
    assert "soak: skipping scenario 'no-such-scenario': unknown scenario" in capsys.readouterr().err
    summary = json.loads((tmp_path / "soak.json").read_text())
    assert summary["scenarios"] == {} and "no-such-scenario" in summary["skipped"]
