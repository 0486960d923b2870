"""Running a study on dask.distributed: an embedded cluster by default, or an existing one.

The driver sends each missing run to the workers as plain data
(:func:`~cybhand_drake.studies.worker.run_one`), takes the rows as they complete
(``as_completed``) and writes each at once (:mod:`~cybhand_drake.studies.dataset`).
Only the driver writes the table. A run that raises is retried once (``retries=1``);
a run whose worker dies is retried once on another (the embedded scheduler's
``allowed-failures`` is 1) and then is a failed row, ``KilledWorker``; the sweep goes on.
"""

from __future__ import annotations

import hashlib
import logging
import os
import sys
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

if TYPE_CHECKING:  # distributed is imported when a study runs, not with this module
    from distributed import Client

from cybhand_drake.errors import ConfigError
from cybhand_drake.studies import dataset
from cybhand_drake.studies.spec import Study
from cybhand_drake.studies.worker import failed_row, run_one

__all__ = ["SPEC_FILE", "embedded_cluster", "run_study"]

#: The spec a study's output folder was made with.
SPEC_FILE = "study.yaml"
#: Environment of the embedded workers: one thread per process for every numerical library.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


@contextmanager
def embedded_cluster(workers: int | None = None, dashboard_address: str = ":8787"):
    """A LocalCluster of ``workers`` processes (default: one per core), one thread each, and its Client.

    A run whose worker dies is tried on one other worker, then fails (KilledWorker).
    If the dashboard's port is taken, another is chosen.
    """
    import dask
    from distributed import Client, LocalCluster

    n = workers or os.cpu_count() or 1
    # The workers' statistical profiler samples the running task's stack every 10 ms under the
    # GIL; it nearly doubled the time of a run (8 one-second runs on one worker: 8.5 s with it, 4.7 s without).
    with dask.config.set({"distributed.scheduler.allowed-failures": 1, "distributed.worker.profile.enabled": False}):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=dashboard_address,
                          silence_logs=logging.CRITICAL, env=WORKER_ENV) as cluster, Client(cluster) as client:
            yield client


@contextmanager
def _client(workers: int | None, scheduler: str | None):
    if scheduler is None:
        with embedded_cluster(workers) as client:
            yield client
        return
    from distributed import Client

    try:
        client = Client(scheduler, timeout="10s")
    except OSError as err:
        raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {err}") from None
    with client:
        yield client


def _check_spec(out: Path, study: Study) -> dict:
    """What ``out/study.yaml`` records of the study; refuses a folder that holds another study's results.

    The record holds a digest of the plan's run_ids, so that the same spec expanding to
    other scenarios (a scenario file edited, new defaults in the package) is refused too,
    rather than adding a second copy of every run to the table.
    """
    plan = hashlib.sha256(" ".join(run.run_id for run in study.runs).encode()).hexdigest()[:16]
    recorded = {"name": study.name, "runs": len(study.runs), "plan": plan, "spec": study.spec}
    path = out / SPEC_FILE
    if path.is_file():
        before = yaml.safe_load(path.read_text())
        if before.get("spec") != study.spec:
            raise ConfigError(f"{out} holds results of another spec ({path} differs); give another --out")
        if before != recorded:
            raise ConfigError(f"{out} holds results of the same spec made into other scenarios (its base scenario "
                              "or the package's defaults changed); give another --out")
    return recorded


def _error_text(error: BaseException) -> str:
    from distributed import KilledWorker

    if isinstance(error, KilledWorker):
        return "KilledWorker: the run's worker died, twice (each try on another worker)"
    text = str(error).splitlines()[0] if str(error) else ""
    return f"{type(error).__name__}: {text}"


def run_study(study: Study, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              client: Client | None = None, keep_logs: bool = False, progress: bool = True) -> dict:
    """Run what is missing of a study into ``out`` (``out/runs/``, one file per run).

    Args:
        study: a validated study.
        out: its output folder; a rerun on the same folder runs only the runs without a file.
        workers: processes of the embedded cluster (default: one per core).
        scheduler: address of an existing Dask scheduler (``tcp://host:8786``) instead.
        client: a ``distributed.Client`` to use instead of either.
        keep_logs: also write each run's folder, as ``cybhand simulate`` does, to ``out/logs/<run_id>/``.
        progress: a progress bar (done, failed, time left) and the dashboard's address on stderr.

    Returns:
        {"runs": in the study, "already": done before, "ran": done now, "failed": failed now,
        "dashboard": the dashboard's address or None}.

    Raises:
        ConfigError: ``out`` holds another spec's results, or the scheduler is unreachable.
    """
    out = Path(out)
    recorded = _check_spec(out, study)
    runs_dir = out / dataset.RUNS
    done = dataset.completed_ids(runs_dir)
    pending = [run for run in study.runs if run.run_id not in done]
    summary = {"runs": len(study.runs), "already": len(study.runs) - len(pending), "ran": 0, "failed": 0, "dashboard": None}
    if not pending:
        return summary
    logs_dir = str((out / "logs").resolve()) if keep_logs else None
    with (nullcontext(client) if client is not None else _client(workers, scheduler)) as client:
        runs_dir.mkdir(parents=True, exist_ok=True)  # once the cluster is there: a refused start writes nothing
        (out / SPEC_FILE).write_text(yaml.safe_dump(recorded, sort_keys=False))
        dataset.remove_partial_files(runs_dir)
        schema = dataset.conform(runs_dir)
        summary["dashboard"] = client.dashboard_link
        if progress:
            print(f"{len(pending)} of {len(study.runs)} runs to do on {len(client.scheduler_info()['workers'])} "
                  f"worker(s); dashboard {client.dashboard_link}", file=sys.stderr)
        _execute(client, pending, runs_dir, schema, logs_dir, summary, progress)
    return summary


def _execute(client, pending, runs_dir: Path, schema, logs_dir, summary: dict, progress: bool) -> None:
    from distributed import as_completed

    from cybhand_drake.progress import progress_bar

    columns = {f"run-{run.run_id}": run.columns() for run in pending}
    futures = [client.submit(run_one, {"columns": run.columns(), "scenario": run.scenario}, logs_dir,
                             key=f"run-{run.run_id}", retries=1) for run in pending]
    total = summary["runs"]
    with progress_bar(total=total, initial=summary["already"], unit="run", enabled=progress, dynamic_ncols=True) as bar:
        for future in as_completed(futures):
            if future.status == "finished":
                row = future.result()
            else:
                summary["failed"] += 1
                row = failed_row(columns[future.key], _error_text(future.exception()))
            grown = dataset.row_schema(row, schema)
            dataset.write_row(runs_dir, row, grown)
            if schema is not None and grown.names != schema.names:
                dataset.conform(runs_dir)  # the first completed run brings the metrics: earlier failed rows get them
            schema = grown
            summary["ran"] += 1
            future.release()
            bar.set_postfix_str(f"failed {summary['failed']}", refresh=False)
            bar.update()
