"""The calibration from the hand's own logs, measured: a learning curve and the models side by side.

Runs :func:`cybhand_drake.analysis.calibration.run` (collect on ``miscalibrated``,
calibrate and train from its first T seconds along the curve, every model on the
paper's trajectory and two not explored, with the camera and with it lost, 10 s each)
and prints its tables. ``cybhand reproduce`` runs the same.

    python benchmarks/calibration.py [--out bench-results] [--curve 5,15,60,240] [--workers 2] [--reuse]

Writes ``OUT/calibration/`` (the collect folder and the calibrations),
``OUT/calibration.json``, ``OUT/calibration.md`` and ``OUT/calibration.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cybhand_drake.analysis.calibration import markdown, run
from cybhand_drake.reproduce import CALIBRATION_CURVE


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench-results", type=Path)
    parser.add_argument("--curve", default=",".join(f"{s:g}" for s in CALIBRATION_CURVE),
                        help="seconds of exploration the calibrations use, comma-separated (default: cybhand reproduce's)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--reuse", action="store_true", help="take OUT/calibration/collect from a former run instead of collecting")
    args = parser.parse_args()
    result = run(args.out, [float(v) for v in args.curve.split(",")], args.workers, args.reuse)
    print(markdown(result))


if __name__ == "__main__":
    main()
