"""The soak benchmark's set-up: its two runs per scenario, its windows, and an unknown scenario skipped."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
soak = pytest.importorskip("soak")


def test_a_run_holding_still_per_scenario_and_hand_and_one_slow_when_asked():
    (hold,) = soak.cases("ideal", "allegro", 600.0, None).values()
    assert hold[0].trajectory.amplitude == (0.0,) * 6 and hold[1] is None and hold[0].simulation.duration == 600.0
    assert hold[0].grasp.hand == "allegro"
    (_, none), (slow, period) = soak.cases("ideal", "cybhand", 60.0, 20.0).values()
    assert none is None and slow.trajectory.period == period == 20.0 and slow.trajectory.amplitude != (0.0,) * 6


def test_error_windows_cover_whole_periods():
    assert soak._window(None) == 10.0 and soak._window(20.0) == 20.0 and soak._window(3.0) == 12.0


def test_an_unknown_scenario_is_skipped_with_a_message(tmp_path, capsys):
    assert soak.main(["--scenario", "no-such-scenario", "--hand", "cybhand", "--out", str(tmp_path)]) == 1  # nothing ran
    assert "soak: skipping scenario 'no-such-scenario': unknown scenario" in capsys.readouterr().err
    summary = json.loads((tmp_path / "soak.json").read_text())
    assert summary["scenarios"] == {} and "no-such-scenario" in summary["skipped"]


def test_a_streamed_run_writes_the_same_logs_as_one_kept_in_memory(tmp_path):
    """Three chunks of 10 s written and dropped as the run goes: the file, read back, is the in-memory table and its metrics."""
    import pandas as pd

    from cybhand_drake.config import ScenarioConfig
    from cybhand_drake.diagram import build_closed_loop
    from cybhand_drake.simulation import LOG_CHUNK_S, simulate

    config = ScenarioConfig.from_dict({"simulation": {"duration": 2.5 * LOG_CHUNK_S}})
    kept = simulate(build_closed_loop(config))
    streamed = simulate(build_closed_loop(config), stream=tmp_path / "logs.parquet")
    assert not list(tmp_path.glob(".*"))  # no partial file left
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "logs.parquet"), kept.logs)
    assert {k: v for k, v in streamed.metrics.items() if "wall" not in k and "real_time" not in k} == \
        {k: v for k, v in kept.metrics.items() if "wall" not in k and "real_time" not in k}
