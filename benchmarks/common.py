"""Timing and memory helpers shared by the benchmarks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import timeit
from pathlib import Path

import numpy as np

__all__ = ["spread", "per_call_us", "planned_description", "run_child", "save_json", "mm"]


def planned_description(hand: str, folder: Path) -> Path:
    """A copy of a shipped hand's folder in ``folder`` whose description gives no grasp values: its grasp is planned. Returns its hand.yaml."""
    import shutil

    import yaml

    from cybhand_drake.hands import hand_path

    shutil.copytree(hand_path(hand).parent, folder, dirs_exist_ok=True)
    description = yaml.safe_load((folder / "hand.yaml").read_text())
    description.pop("grasp", None)
    (folder / "hand.yaml").write_text(yaml.safe_dump(description, sort_keys=False))
    return folder / "hand.yaml"


def save_json(path, data) -> Path:
    """Write a benchmark's results as indented JSON at ``path``, its folder made if need be."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2))
    return path


def mm(value) -> str:
    """A length in metres as millimetres for a table, "–" for none."""
    return "–" if value is None else f"{value * 1e3:.3f} mm"


def spread(samples) -> dict:
    """Median and interquartile range of repeated measurements (same unit as the samples)."""
    q1, median, q3 = np.percentile(np.asarray(samples, float), [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3), "repeats": len(samples)}


def per_call_us(calls, repeats: int, number: int) -> dict:
    """Wall time of one call [µs]: ``repeats`` timings of ``number`` calls each, summarised by :func:`spread`.

    Args:
        calls: a list of zero-argument callables, one per configuration; each timing
            cycles through them, so every configuration counts alike.
    """
    n = len(calls)

    def loop():
        for k in range(number):
            calls[k % n]()

    loop()  # warm caches and lazily built objects
    return spread([t / number * 1e6 for t in timeit.repeat(loop, number=1, repeat=repeats)])


#: Every child runs its numerical libraries on one thread, as training does: the
#: machines this runs on have few cores, often shared, where extra threads spin.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def run_child(args: list[str], out_json: Path) -> tuple[dict, float, float]:
    """Run ``python args…`` in a child process (one thread, see ONE_THREAD) that writes its results to ``out_json``.

    Returns:
        (the child's results, its peak resident memory [MB], its wall time [s]).

    Raises:
        RuntimeError: the child failed (its exit status and the end of its stderr).
    """
    out_json = Path(out_json)
    out_json.parent.mkdir(parents=True, exist_ok=True)
    log = out_json.with_suffix(".stderr")
    start = time.perf_counter()
    with open(log, "w") as stderr:
        child = subprocess.Popen(
            [sys.executable, *args], stdout=subprocess.DEVNULL, stderr=stderr, env=os.environ | ONE_THREAD
        )
        _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    code = child.returncode = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise RuntimeError(f"{' '.join(args)} failed with status {code}:\n{log.read_text()[-2000:]}")
    # ru_maxrss is in kilobytes on Linux.
    return json.loads(out_json.read_text()), usage.ru_maxrss / 1024, wall
