"""Studies of many closed-loop runs: parameter grids and Monte Carlo on dask.distributed.

A study is only a driver: it turns a spec (:mod:`~cybhand_drake.studies.spec`) into
plain scenario dicts, hands them to worker processes that call the same
``build_closed_loop`` / ``simulate`` a user calls (:mod:`~cybhand_drake.studies.worker`),
and gathers plain rows into a Parquet table, one file per run
(:mod:`~cybhand_drake.studies.dataset`), written as each run completes
(:mod:`~cybhand_drake.studies.engine`); :mod:`~cybhand_drake.studies.report` draws the
figures and writes report.md. The simulation never imports this package.

    cybhand sweep workspace --out results/workspace      # a shipped study (cybhand sweep --list)
    cybhand sweep-report results/workspace
"""

from cybhand_drake.studies.dataset import read_runs
from cybhand_drake.studies.engine import embedded_cluster, run_study
from cybhand_drake.studies.report import write_report
from cybhand_drake.studies.spec import Run, Study, load_study, shipped_studies

__all__ = ["Study", "Run", "load_study", "shipped_studies", "run_study", "embedded_cluster", "read_runs", "write_report"]

