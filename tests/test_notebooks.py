"""Every notebook is committed without outputs, and CYBHAND_QUICK=1 shortens what it runs.

The notebooks are run by the docs build (quick mode, a cell that raises fails the build), and
``tests/test_docs.py`` checks their pages' outputs.
"""

from pathlib import Path

import nbformat
import pytest

from cybhand_drake.config import PatternConfig
from cybhand_drake.reproduce import QUICK, experiment, quick_requested

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path):
    cells = [c for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code"]
    assert cells and all(c.outputs == [] and c.execution_count is None for c in cells)


@pytest.mark.parametrize("value, quick", [("1", True), ("0", False), ("", False)])
def test_the_quick_flag_shortens_the_experiment(monkeypatch, value, quick):
    monkeypatch.setenv("CYBHAND_QUICK", value)
    assert quick_requested() is quick
    patterns, networks, scenario = experiment(quick=quick_requested())
    if quick:
        assert patterns.trajectories == QUICK["patterns"]["trajectories"] and scenario.simulation.duration == QUICK["duration"]
        assert {name: c.max_epochs for name, c in networks.items()} == QUICK["epochs"]
    else:
        assert patterns == PatternConfig() and scenario.simulation.duration == 5.0
