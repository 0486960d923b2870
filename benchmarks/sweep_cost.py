"""What a study costs: runs per hour per worker, scaling from 1 to 2 workers, per-run overhead.

The same batch of short runs of the paper's scenario (each its own seed) is swept by
``run_study`` on an embedded cluster of 1 worker, then of 2, on warm workers (each has
done one run before timing: kernels loaded, modules imported), each ``--repeats`` times
into a fresh folder. Per-run overhead is a run's wall time on its worker minus the time
inside the simulator's stepping (``run_wall_time_s − wall_time_s``): building the
diagram, the reach check, the logs and metrics. Medians throughout.

    python benchmarks/sweep_cost.py --runs 8 --duration 1 --repeats 3 --json sweep.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from cybhand_drake.studies import Study, embedded_cluster, read_runs, run_study
from cybhand_drake.studies.worker import run_one

__all__ = ["measure"]


def _batch(runs: int, duration: float, seed: int) -> Study:
    return Study.from_spec({"samples": runs, "duration": duration, "seed": seed}, name="sweep_cost")


def _warm(client) -> None:
    """One run on every worker, so that timing starts with kernels loaded and modules imported."""
    run = _batch(1, 0.05, seed=10**6).runs[0]
    task = {"columns": run.columns(), "scenario": run.scenario}
    workers = list(client.scheduler_info()["workers"])
    client.gather([client.submit(run_one, task, workers=[w], pure=False, allow_other_workers=False) for w in workers])


def measure(runs: int, duration: float, repeats: int) -> dict:
    """Sweep ``runs`` runs of ``duration`` [s] on 1 and on 2 warm workers, ``repeats`` times each."""
    walls, overhead, stepping = {1: [], 2: []}, [], []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            with embedded_cluster(workers, dashboard_address=":0") as client:
                _warm(client)
                for k in range(repeats):
                    out = Path(tmp) / f"{workers}-{k}"
                    start = time.perf_counter()
                    run_study(_batch(runs, duration, seed=k), out, client=client, progress=False)
                    walls[workers].append(time.perf_counter() - start)
                    table = read_runs(out)
                    if workers == 1:
                        overhead += list(table["run_wall_time_s"] - table["wall_time_s"])
                        stepping += list(table["wall_time_s"])
    wall_1, wall_2 = float(np.median(walls[1])), float(np.median(walls[2]))
    return {
        "runs": runs, "duration_s": duration, "repeats": repeats,
        "batch_wall_s": {"1_worker": walls[1], "2_workers": walls[2]},
        "sweep_runs_per_hour_per_worker": runs / wall_1 * 3600,
        "sweep_scaling_efficiency_2_workers": wall_1 / wall_2 / 2,
        "sweep_overhead_s_per_run": float(np.median(overhead)),
        "stepping_s_per_run": float(np.median(stepping)),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs per batch")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time of each run [s]")
    parser.add_argument("--repeats", type=int, default=3, help="batches per cluster size")
    parser.add_argument("--json", required=True, help="where to write the results")
    args = parser.parse_args()
    Path(args.json).write_text(json.dumps(measure(args.runs, args.duration, args.repeats), indent=2))


if __name__ == "__main__":
    main()
