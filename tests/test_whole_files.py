"""A run killed while it writes leaves only whole files; one stopped by SIGINT or SIGTERM says so and keeps its logs."""

import json
import os
import random
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from cybhand_drake.atomic import is_partial
from cybhand_drake.cli import EXIT_SIGNAL_BASE
from cybhand_drake.config import load_scenario


#: The files of a run, each with a reader that fails on a cut-short file.
READERS = {
    "logs.csv": pd.read_csv,
    "logs.parquet": pd.read_parquet,
    "config.yaml": load_scenario,
    "environment.json": lambda p: json.loads(p.read_text()),
    "metrics.json": lambda p: json.loads(p.read_text()),
}


def _simulate(out, duration, stderr):
    """``cybhand simulate`` in a child process working in the folder of ``out``."""
    argv = [sys.executable, "-m", "cybhand_drake.cli", "simulate", "--duration", str(duration), "--out", out.name]
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=stderr, cwd=out.parent)


def _wait_for(condition, timeout=120.0, poll=0.0005):
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise TimeoutError
        time.sleep(poll)


@pytest.mark.slow
def test_a_run_killed_while_it_writes_leaves_only_whole_files(tmp_path):
    """SIGKILL at random moments of the writing (which takes some 0.1 s), five times."""
    rng = random.Random(os.environ.get("CYBHAND_KILL_SEED", 14))
    cut_short = 0
    for attempt in range(5):
        out = tmp_path / f"run{attempt}"
        child = _simulate(out, 1.0, subprocess.DEVNULL)
        _wait_for(out.exists)  # write_results makes the folder, then writes
        time.sleep(rng.uniform(0.0, 0.15))
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=60)
        names = sorted(p.name for p in out.iterdir())
        final = [n for n in names if not is_partial(n)]
        assert set(final) <= set(READERS), names
        for name in final:
            READERS[name](out / name)  # raises on a half-written file
        if "metrics.json" in final:  # written last: the others are there and whole
            assert set(final) == set(READERS)
        cut_short += len(final) < len(READERS)
    print(f"\n{cut_short} of 5 runs killed before all their files were written")


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_run_which_writes_its_logs_with_status_interrupted(tmp_path, signum, code):
    out, stderr = tmp_path / "run", tmp_path / "stderr.txt"
    with open(stderr, "w") as err:
        child = _simulate(out, 5.0, err)
        _wait_for(lambda: "simulating" in stderr.read_text(), poll=0.01)  # the simulation is running
        child.send_signal(signum)
        assert child.wait(timeout=60) == EXIT_SIGNAL_BASE + signum == code
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and signal.Signals(signum).name in metrics["message"]
    logs = pd.read_csv(out / "logs.csv")
    assert 0.0 < logs["t [s]"].iloc[-1] < 5.0 and abs(logs["t [s]"].iloc[-1] - metrics["sim_time_s"]) < 1e-9
    assert "cybhand: interrupted: at t = " in stderr.read_text()
    assert sorted(p.name for p in out.iterdir()) == sorted(READERS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "stderr.txt"]  # nothing outside --out
