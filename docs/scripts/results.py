"""The results pages' tables, drawn at every build from the JSON the commands wrote.

A page line ``<!-- reference: results NAME -->`` is replaced (:mod:`reference`) by the
table NAME of :data:`TABLES`, rendered by the same function that prints it when its
command runs (the reproduce report, the benchmarks' ``table``/``markdown``, the studies'
``grid_table``) from the files in ``docs/results/data/``, which
``python benchmarks/docs_data.py`` refreshes. An unknown name or a missing file fails
the build: a table cannot go stale or vanish silently.

A page that must read as it is (on GitHub, not only in the built site) holds the table
itself, between ``<!-- table: NAME -->`` and ``<!-- /table -->``: ``docs_data.py``
rewrites it there (:func:`refresh_static`), and a test checks that it is the table the
data give (:func:`static_tables`).
"""

from __future__ import annotations

import functools
import json
import re
import sys
from pathlib import Path

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "docs" / "results" / "data"


def _json(name: str):
    return json.loads((DATA / name).read_text())


@functools.cache
def _benchmark(name: str):
    """A module of ``benchmarks/`` (a folder of scripts, not a package)."""
    if str(ROOT / "benchmarks") not in sys.path:
        sys.path.insert(0, str(ROOT / "benchmarks"))
    return __import__(name)


def _calibration():
    """The calibration study's tables (its data: the reproduce run's)."""
    from cybhand_drake.analysis import calibration

    return calibration


def _learning(hand: str, kind: str) -> str:
    """A table of the learning-curve study on a hand (``benchmarks/calibration.py --scenario HAND``'s data)."""
    result, tables = _json(f"learning_{hand}.json"), _calibration()
    if kind == "curve":
        return tables.curve_table(result)
    if kind == "curve.camera":
        return tables.curve_table(result, scenario="camera")
    if kind == "maps":
        return tables.maps_table(result)
    if kind == "occluded":
        return tables.side_by_side(result, "camera lost at 1 s")
    return tables.markdown(result)


def _reproduce(table: str) -> str:
    from cybhand_drake.reproduce import report_tables

    return report_tables(DATA / "reproduce")[table]


def _summary(name: str) -> tuple[pd.DataFrame, str]:
    """A study's summary table and the metric its figures show."""
    from cybhand_drake.studies.spec import spec_metrics

    folder = DATA / "studies" / name
    spec = yaml.safe_load((folder / "study.yaml").read_text())["spec"]
    return pd.read_csv(folder / "summary.csv"), spec_metrics(spec)[0]


def _study(name: str, x: str, y: str, controller: str | None, scale: float, metric: str | None = None,
           where: dict | None = None) -> str:  # fmt: skip
    """:func:`~cybhand_drake.studies.report.grid_table` of a study's summary (``metric`` default: the figures')."""
    from cybhand_drake.studies.report import grid_table

    summary, shown = _summary(name)
    return grid_table(summary, x, y, metric or shown, controller, scale, where)


def _kept_range(name: str, key: str, by: tuple[str, ...] = ("controller",)) -> str:
    from cybhand_drake.studies.report import kept_range_table

    return kept_range_table(_summary(name)[0], key, by)


#: The hands of the object-size study, a table each.
SIZE_STUDY_HANDS = ("cybhand", "three_finger", "allegro")


def _study_controllers(name: str) -> str:
    """Per controller: runs, grasp kept with its Wilson interval, the metric's median, 95th percentile and worst."""
    summary, metric = _summary(name)
    lines = [f"| mapper | grasp kept (95 % interval) | {metric} median | 95th pct | worst |", "|---|---|---|---|---|"]
    for r in summary.itertuples(index=False):
        r = r._asdict()
        lines.append(f"| {r['controller']} | {r['ok']} / {r['runs']} = {r['kept_rate']:.2f} ({r['kept_rate_low95']:.2f}–{r['kept_rate_high95']:.2f}) | "
                     f"{r[f'{metric}_median'] * 1e3:.3f} mm | {r[f'{metric}_q95'] * 1e3:.3f} mm | {r[f'{metric}_max'] * 1e3:.3f} mm |")  # fmt: skip
    return "\n".join(lines)


#: Table name → the function that draws it.
TABLES = {
    "reproduce.training": lambda: _reproduce("training"),
    "reproduce.ideal": lambda: _reproduce("ideal"),
    "reproduce.realistic": lambda: _reproduce("realistic"),
    "reproduce.linearization": lambda: _reproduce("linearization"),
    "tracking_sweep": lambda: _benchmark("tracking_sweep").table(_json("tracking_sweep.json")),
    "pose_sources": lambda: _benchmark("pose_sources").table(_json("pose_sources.json")),
    "error_budget": lambda: _benchmark("error_budget").table(_json("error_budget.json")),
    "hands": lambda: _benchmark("hands").table(_json("hands.json")),
    "realistic_gains": lambda: _benchmark("realistic_gains").table(_json("realistic_gains.json")),
    "soak": lambda: _benchmark("soak").table(_json("soak.json")),
    "soak.hold": lambda: _benchmark("soak").table(_json("soak_hold.json")),
    "creep": lambda: _benchmark("creep").table(_json("creep.json")),
    "grasps": lambda: _benchmark("grasps").table(_json("grasps.json")),
    "grasps.range": lambda: _benchmark("grasps").range_table(_json("grasps.json")),
    "faults": lambda: _benchmark("faults").table(_json("faults.json")),
    "faults.three_fingers": lambda: _benchmark("faults").three_fingers_table(_json("faults.json")),
    "bench": lambda: _benchmark("bench").markdown(_json("bench.json")),
    "calibration.occluded": lambda: _calibration().side_by_side(_json("reproduce/calibration.json"), "camera lost at 1 s"),
    "calibration.camera": lambda: _calibration().side_by_side(_json("reproduce/calibration.json"), "camera"),
    "calibration.maps": lambda: _calibration().maps_table(_json("reproduce/calibration.json")),
    "calibration.all": lambda: _calibration().markdown(_json("reproduce/calibration.json")),
    **{f"learning.{hand}.{kind}": (lambda hand=hand, kind=kind: _learning(hand, kind))
       for hand in ("miscalibrated", "unmodelled") for kind in ("curve", "curve.camera", "maps", "occluded", "all")},
    "singular": lambda: _benchmark("singular").table(_json("singular.json")),
    "odometry_budget": lambda: _benchmark("odometry_budget").table(_json("odometry_budget.json")),
    "study.workspace": lambda: _study("workspace", "trajectory.amplitude[1]", "trajectory.period", "analytic", 1e6),
    "study.gains": lambda: _study("gains", "gains.kd", "gains.kp", "analytic", 1e3),
    "study.robustness": lambda: _study_controllers("robustness"),
    **{f"study.object_size.{hand}": (lambda hand=hand: _study("object_size", "controller", "grasp.object", None, 1e6, where={"grasp.hand": hand}))
       for hand in SIZE_STUDY_HANDS},
    **{f"study.object_size.sigma.{hand}": (lambda hand=hand: _study("object_size", "controller", "grasp.object", None, 1e3,
                                                                    "min_finger_sigma_m_per_rad", {"grasp.hand": hand}))
       for hand in SIZE_STUDY_HANDS},
    "study.object_size.kept": lambda: _kept_range("object_size", "grasp.object", ("grasp.hand", "controller")),
}


def table(name: str) -> str:
    """The table NAME of :data:`TABLES`.

    Raises:
        KeyError: an unknown name, or a data file that is missing (the message says how to make it).
    """
    if name not in TABLES:
        raise KeyError(f"no results table {name!r}; the tables are {list(TABLES)}")
    try:
        return TABLES[name]()
    except FileNotFoundError as err:
        raise KeyError(f"results table {name!r} needs {err.filename}: run python benchmarks/docs_data.py") from None


#: A table written into a page: ``<!-- table: NAME -->``, the table, ``<!-- /table -->``.
STATIC = re.compile(r"^<!-- table: (?P<name>[a-z_.]+) -->\n(?P<body>.*?)^<!-- /table -->$", re.MULTILINE | re.DOTALL)


def static_tables(text: str) -> list[tuple[str, str]]:
    """(name, the table as the page holds it) of every table written into a page's text."""
    return [(m.group("name"), m.group("body").strip()) for m in STATIC.finditer(text)]


def refresh_static(path: Path) -> bool:
    """Rewrite the tables written into a page from the data; whether the page changed."""
    text = path.read_text()
    fresh = STATIC.sub(lambda m: f"<!-- table: {m.group('name')} -->\n{table(m.group('name')).strip()}\n<!-- /table -->", text)
    if fresh != text:
        path.write_text(fresh)
    return fresh != text
