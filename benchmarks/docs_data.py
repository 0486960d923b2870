"""Refresh the data behind the documentation's results tables: docs/results/data/.

Runs each command whose results the pages show, into ``--work`` (default
``bench-results/docs``), and copies the JSON (and the studies' summaries and figures) it wrote into
``docs/results/data/``, where the docs build reads them (``docs/scripts/results.py``), and
rewrites the tables that pages hold themselves (``<!-- table: NAME -->``).
Each step is one of :data:`STEPS`; ``--only`` picks some, ``--reuse`` keeps a step's
work folder when it is already there (and the learning steps' collect, when only it is:
delete a step's JSON to run it again on the same exploration). On 2 cores the whole refresh takes about an
hour, most of it the robustness study (``--robustness-samples`` draws × 3 mappers).

    python benchmarks/docs_data.py [--only reproduce,faults] [--reuse] [--robustness-samples 60]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

from cybhand_drake.studies import shipped_studies
from cybhand_drake.studies.spec import study_path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "results" / "data"
HERE = Path(__file__).resolve().parent
CLI = [sys.executable, "-m", "cybhand_drake.cli"]
#: The files of a reproduce folder the report reads.
REPRODUCE_FILES = ("config.json", "environment.json", "timings.json", "networks/*/evaluation.json", "runs/*/metrics.json",
                   "linearization/*/summary.json", "calibration.json")  # fmt: skip
#: The figure of a reproduce folder the calibration page shows (its tables read reproduce/calibration.json).
CALIBRATION_FIGURE = "calibration.png"


def _run(args: list[str], findings: bool = False) -> None:
    """Run a command; with ``findings``, exit status 1 is a check that failed (its results are written), not an error."""
    print("docs_data:", " ".join(str(a) for a in args), file=sys.stderr, flush=True)
    status = subprocess.run([str(a) for a in args], cwd=ROOT).returncode
    if status == 1 and findings:
        print("docs_data: a check failed; its results are shown as they are", file=sys.stderr)
    elif status != 0:
        raise SystemExit(f"docs_data: {' '.join(str(a) for a in args)} failed with exit status {status}")


def _copy(source: Path, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)


def reproduce(work: Path, reuse: bool, samples: int) -> None:
    if not (reuse and (work / "report.md").exists()):
        _run(CLI + ["reproduce", "--out", work, "--quiet"])
    for pattern in REPRODUCE_FILES:
        for path in work.glob(pattern):
            _copy(path, DATA / "reproduce" / path.relative_to(work))
    _copy(work / CALIBRATION_FIGURE, DATA / CALIBRATION_FIGURE)


def _benchmark(script: str, json_name: str, *, out_flag: str = "--out", findings: bool = False, figures: tuple = (),
               options: tuple[str, ...] = (), saved_as: str | None = None, reusable: str | None = None):  # fmt: skip
    """A step that runs ``benchmarks/SCRIPT [OPTIONS]`` and copies its JSON (as ``saved_as``) and ``figures`` (``findings``: see :func:`_run`).

    ``reusable``: a folder of the step's work (relative to it) that the script takes again with its own ``--reuse``
    when the step is reused and the folder is there, though the JSON is not (the calibration study's collect).
    """

    def step(work: Path, reuse: bool, samples: int) -> None:
        if not (reuse and (work / json_name).exists()):
            target = work if out_flag == "--out" else work / json_name
            again = ("--reuse",) if reuse and reusable and (work / reusable).is_dir() else ()
            _run([sys.executable, HERE / script, *options, *again, out_flag, target], findings)
        _copy(work / json_name, DATA / (saved_as or json_name))
        for name in figures:  # a name, or (its name, the name it is saved as)
            source, saved = (name, name) if isinstance(name, str) else name
            _copy(work / source, DATA / saved)

    return step


def odometry_budget(work: Path, reuse: bool, samples: int) -> None:
    """``benchmarks/odometry_budget.py`` on the models the ``learning_unmodelled`` step left (run it first)."""
    if not (reuse and (work / "odometry_budget.json").exists()):
        _run([sys.executable, HERE / "odometry_budget.py", "--study", work.parent / "learning_unmodelled", "--json", work / "odometry_budget.json"])
    _copy(work / "odometry_budget.json", DATA / "odometry_budget.json")


def _study(name: str):
    """A step that runs the shipped study NAME (the robustness study with ``samples`` draws) and copies its summary."""

    def step(work: Path, reuse: bool, samples: int) -> None:
        if not (reuse and (work / "summary.csv").exists()):
            spec = yaml.safe_load(study_path(name).read_text())
            if "samples" in spec:
                spec["samples"] = samples
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / f"{name}.yaml"
                path.write_text(f"# {shipped_studies()[name]}\n" + yaml.safe_dump(spec, sort_keys=False))
                _run(CLI + ["sweep", path, "--out", work, "--quiet"])
        for path in [work / "summary.csv", work / "study.yaml", *sorted((work / "figures").glob("*.png"))]:
            _copy(path, DATA / "studies" / name / path.relative_to(work))

    return step


#: Step name → what it runs.
STEPS = {
    "reproduce": reproduce,
    "tracking_sweep": _benchmark("tracking_sweep.py", "tracking_sweep.json"),
    "faults": _benchmark("faults.py", "faults.json"),
    "pose_sources": _benchmark("pose_sources.py", "pose_sources.json", out_flag="--json"),
    "error_budget": _benchmark("error_budget.py", "error_budget.json", out_flag="--json"),
    "hands": _benchmark("hands.py", "hands.json", out_flag="--json"),
    "creep": _benchmark("creep.py", "creep.json", figures=("creep.png",)),
    "grasps": _benchmark("grasps.py", "grasps.json", figures=("grasps.png",)),
    "realistic_gains": _benchmark("realistic_gains.py", "realistic_gains.json", out_flag="--json"),
    "soak": _benchmark("soak.py", "soak.json", findings=True, options=("--planned",)),
    "soak_hold": _benchmark("soak.py", "soak.json", findings=True, options=("--hand", "cybhand", "--hold", "2000"), saved_as="soak_hold.json"),
    "bench": _benchmark("bench.py", "bench.json"),
    "singular": _benchmark("singular.py", "singular.json", figures=("singular.png",)),
    "learning_miscalibrated": _benchmark("calibration.py", "calibration.json", options=("--scenario", "miscalibrated"),
                                         figures=(("calibration.png", "learning_miscalibrated.png"),), saved_as="learning_miscalibrated.json",
                                         reusable="calibration/collect"),  # fmt: skip
    "learning_unmodelled": _benchmark("calibration.py", "calibration.json", options=("--scenario", "unmodelled"),
                                      figures=(("calibration.png", "learning_unmodelled.png"),), saved_as="learning_unmodelled.json",
                                      reusable="calibration/collect"),  # fmt: skip
    "odometry_budget": odometry_budget,
    "workspace": _study("workspace"),
    "gains": _study("gains"),
    "robustness": _study("robustness"),
    "object_size": _study("object_size"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help=f"comma-separated steps (default all: {','.join(STEPS)})")
    parser.add_argument("--work", type=Path, default=ROOT / "bench-results" / "docs", help="folder of the runs")
    parser.add_argument("--reuse", action="store_true", help="keep a step's results when its folder has them")
    parser.add_argument("--robustness-samples", type=int, default=60, help="draws of the robustness study (default 60)")
    args = parser.parse_args()
    names = args.only.split(",") if args.only else list(STEPS)
    unknown = sorted(set(names) - set(STEPS))
    if unknown:
        parser.error(f"unknown steps {unknown}; known: {', '.join(STEPS)}")
    for name in names:
        STEPS[name](args.work / name, args.reuse, args.robustness_samples)
    sys.path.insert(0, str(ROOT / "docs" / "scripts"))
    from results import refresh_static

    rewritten = [p for p in sorted((ROOT / "docs").rglob("*.md")) if refresh_static(p)]
    print(f"docs_data: {', '.join(names)} in {DATA}; tables rewritten in {[str(p.relative_to(ROOT)) for p in rewritten]}", file=sys.stderr)


if __name__ == "__main__":
    main()
