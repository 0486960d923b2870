"""What a study costs: runs per hour per worker, scaling from 1 to 2 workers, per-run overhead.

The same batch of short runs of the paper's scenario (each its own seed) is swept by
``run_study`` on an embedded cluster of 1 worker and on one of 2, warm workers (each has
done one run before timing: kernels loaded, modules imported), each ``--repeats`` times
into a fresh folder. The same batches also run in plain processes (a ``multiprocessing``
pool, no Dask, no files), warm too: their 1 → 2 scaling is what the machine itself
gives at that moment (on shared cores, other work lowers both alike). Per-run overhead
is a run's wall time on its worker minus the time inside the simulator's stepping
(``run_wall_time_s − wall_time_s``): building the diagram, the reach check, the logs
and metrics. Medians throughout.

    python benchmarks/sweep_cost.py --runs 8 --duration 1 --repeats 3 --json sweep.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from cybhand_drake.studies import Study, embedded_cluster, read_runs, run_study
from cybhand_drake.studies.worker import run_one

__all__ = ["measure"]


def _batch(runs: int, duration: float, seed: int) -> Study:
    # A cost: no error figure is read, so no start-up is left out (a --quick run is shorter than the default one).
    return Study.from_spec({"set": {"simulation.settle_s": 0.0}, "samples": runs, "duration": duration, "seed": seed},
                           name="sweep_cost")


def _warm(client) -> None:
    """One run on every worker, so that timing starts with kernels loaded and modules imported."""
    run = _batch(1, 0.05, seed=10**6).runs[0]
    task = {"columns": run.columns(), "scenario": run.scenario}
    workers = list(client.scheduler_info()["workers"])
    client.gather([client.submit(run_one, task, workers=[w], pure=False, allow_other_workers=False) for w in workers])


def _tasks(study: Study) -> list[dict]:
    return [{"columns": run.columns(), "scenario": run.scenario} for run in study.runs]


def _warm_process(ready) -> None:
    run_one(_tasks(_batch(1, 0.05, seed=10**6))[0])
    ready.wait()


def _pool(stack: ExitStack, workers: int):
    """A pool of ``workers`` plain processes, each warm (it has done one run) before this returns."""
    context = multiprocessing.get_context("spawn")
    ready = context.Barrier(workers + 1)
    pool = stack.enter_context(context.Pool(workers, initializer=_warm_process, initargs=(ready,)))
    ready.wait()
    return pool


def measure(runs: int, duration: float, repeats: int) -> dict:
    """Sweep ``runs`` runs of ``duration`` [s] on 1 and on 2 warm workers, ``repeats`` times each.

    The four set-ups (Dask with 1 and 2 workers, plain pools of 1 and 2 processes) are
    all up at once and take turns within each repeat, so that a change in the machine's
    load falls on them alike.
    """
    walls = {key: [] for key in ("dask_1", "dask_2", "plain_1", "plain_2")}
    overhead, stepping = [], []
    with tempfile.TemporaryDirectory() as tmp, ExitStack() as stack:
        clients = {n: stack.enter_context(embedded_cluster(n, dashboard_address=":0")) for n in (1, 2)}
        for client in clients.values():
            _warm(client)
        pools = {n: _pool(stack, n) for n in (1, 2)}
        for k in range(repeats):
            batch = _batch(runs, duration, seed=k)
            for n, client in clients.items():
                out = Path(tmp) / f"{n}-{k}"
                start = time.perf_counter()
                run_study(batch, out, client=client, progress=False)
                walls[f"dask_{n}"].append(time.perf_counter() - start)
                if n == 1:
                    table = read_runs(out)
                    overhead += list(table["run_wall_time_s"] - table["wall_time_s"])
                    stepping += list(table["wall_time_s"])
            for n, pool in pools.items():
                start = time.perf_counter()
                pool.map(run_one, _tasks(batch), chunksize=1)
                walls[f"plain_{n}"].append(time.perf_counter() - start)
    median = {key: float(np.median(values)) for key, values in walls.items()}
    return {
        "runs": runs, "duration_s": duration, "repeats": repeats, "batch_wall_s": walls,
        "sweep_runs_per_hour_per_worker": runs / median["dask_1"] * 3600,
        "sweep_scaling_efficiency_2_workers": median["dask_1"] / median["dask_2"] / 2,
        "plain_process_scaling_efficiency_2": median["plain_1"] / median["plain_2"] / 2,
        "sweep_over_plain_1_worker": median["dask_1"] / median["plain_1"],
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
