"""What a worker process does with one run: plain data in, one plain row out.

pydrake systems do not pickle, so a worker builds its own diagram from the run's
scenario dict with the same :func:`~cybhand_drake.diagram.build_closed_loop` and
:func:`~cybhand_drake.simulation.simulate` a user calls. What it can reuse it makes
once per process: importing this module loads the compiled kernels (numba's cache),
and the neural mapper's checkpoint is read once per file
(:func:`cybhand_drake.systems.neural.load_mapper_network`). Nothing here needs Dask:
the function runs as well in a plain loop.
"""

from __future__ import annotations

import os
import socket
import time
import warnings
from pathlib import Path

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.simulation import simulate, write_results

__all__ = ["run_one", "failed_row", "worker_name"]


def worker_name() -> str:
    """host:pid of this process, recorded in each row it makes."""
    return f"{socket.gethostname()}:{os.getpid()}"


def run_one(task: dict, logs_dir: str | None = None) -> dict:
    """Build, check and simulate one run; its row.

    Args:
        task: ``{"columns": {...}, "scenario": {...}}``: the row's identifying columns
            (:meth:`~cybhand_drake.studies.spec.Run.columns`) and the complete scenario dict.
        logs_dir: if given, the run's folder ``logs_dir/<run_id>`` as ``cybhand simulate`` writes it.

    Returns:
        the identifying columns, every metrics key of the run (``status`` among them),
        ``message`` (why a run stopped early, else None), ``error`` (None),
        ``warnings`` (the distinct warnings the run gave, the first line of each, one per
        line, else None: a worker's warnings belong to its row, not to the sweep's terminal),
        ``run_wall_time_s`` (the whole run on the worker: building, checking, simulating,
        metrics [s]) and ``worker``.

    Raises:
        CybhandError: the scenario cannot be built, or :func:`~cybhand_drake.simulation.simulate`
            refuses it (an unreachable trajectory, a run no longer than settle_s): the study
            records a failed row.
    """
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # every run records its own, not only a process's first
        config = ScenarioConfig.from_dict(task["scenario"])
        loop = build_closed_loop(config)
        result = simulate(loop)
        if logs_dir is not None:
            write_results(result, loop, Path(logs_dir) / task["columns"]["run_id"])
    metrics = dict(result.metrics)
    message = metrics.pop("message", None) or None
    noted = "\n".join(dict.fromkeys(str(w.message).splitlines()[0] for w in caught)) or None
    return {**task["columns"], **metrics, "message": message, "error": None, "warnings": noted,
            "run_wall_time_s": time.perf_counter() - start, "worker": worker_name()}


def failed_row(columns: dict, error: str) -> dict:
    """The row of a run that raised or killed its worker (after its retry)."""
    return {**columns, "status": "failed", "message": None, "error": error, "warnings": None, "run_wall_time_s": None,
            "worker": None}
