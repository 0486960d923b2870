"""The same scenario and seed give bit-identical logs in two separate processes."""

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

pytestmark = pytest.mark.slow

#: The second process runs with one thread for every numerical library and another hash seed.
ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")}


def _run(out, env):
    argv = [sys.executable, "-m", "cybhand_drake.cli", "simulate", "--quiet", "--duration", "0.3", "--settle", "0.1", "--out", str(out)]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300, env={**os.environ, **env})
    assert proc.returncode == 0, proc.stderr
    return pd.read_parquet(out / "logs.parquet")


def test_two_processes_give_bit_identical_logs(tmp_path):
    first = _run(tmp_path / "a", {"PYTHONHASHSEED": "1"})
    second = _run(tmp_path / "b", {"PYTHONHASHSEED": "2", **ONE_THREAD})
    assert list(first.columns) == list(second.columns) and len(first) == 61
    a, b = first.to_numpy(), second.to_numpy()
    assert a.dtype == b.dtype == np.float64
    assert np.array_equal(a, b, equal_nan=True)  # exactly: not one bit differs
    assert a.view(np.uint64).tobytes() == b.view(np.uint64).tobytes()
    assert (tmp_path / "a" / "logs.csv").read_bytes() == (tmp_path / "b" / "logs.csv").read_bytes()
