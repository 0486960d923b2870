"""The hand learned from its own logs, measured: learning curves of the calibration and of the networks, side by side.

Runs :func:`cybhand_drake.analysis.calibration.run`: collect on ``--scenario`` (the
``miscalibrated`` hand, whose errors a kinematic calibration expresses, or the
``unmodelled`` one, with periodic encoder errors and compliant joints that none does),
then from its first T seconds, for each T of the curve, calibrate and learn a network
each way of :data:`~cybhand_drake.analysis.calibration.LEARNERS` (fine-tuned from the
network taught by the model, the hybrid on the calibrated model, from nothing), and run
every model on the paper's trajectory and two not explored, with the camera and with it
lost, 10 s each. ``cybhand reproduce`` runs one point of it.

    python benchmarks/calibration.py [--scenario miscalibrated] [--out bench-results] [--curve 15,60,240,600] [--workers 2] [--noise-seeds 4] [--reuse]

Writes ``OUT/calibration/`` (the collect folder, the calibrations and the networks),
``OUT/calibration.json``, ``OUT/calibration.md`` and ``OUT/calibration.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cybhand_drake.analysis.calibration import HANDS, LEARNERS, markdown, run

#: The study's learning curve: seconds of exploration each calibration and network learns from.
CURVE = (15.0, 60.0, 240.0, 600.0)
#: Draws of the sensors' noise each comparison runs at: with the camera lost, one run's error is set by the noise of its
#: first second (the calibrated model's, on the paper run, 0.07-0.20 mm over 8 seeds).
NOISE_SEEDS = 4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=HANDS, default=HANDS[0], help="the hand collected on and compared on (default miscalibrated)")
    parser.add_argument("--out", default="bench-results", type=Path)
    parser.add_argument("--curve", default=",".join(f"{s:g}" for s in CURVE), help="seconds of exploration, comma-separated")
    parser.add_argument("--learners", default=",".join(LEARNERS), help=f"comma-separated, of {', '.join(LEARNERS)} (default all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--noise-seeds", type=int, default=NOISE_SEEDS, help=f"draws of the sensors' noise per comparison (default {NOISE_SEEDS})")
    parser.add_argument("--reuse", action="store_true", help="take OUT/calibration/collect from a former run instead of collecting")
    args = parser.parse_args()
    learners = tuple(args.learners.split(","))
    unknown = sorted(set(learners) - set(LEARNERS))
    if unknown:
        parser.error(f"unknown learners {unknown}; known: {', '.join(LEARNERS)}")
    result = run(args.out, [float(v) for v in args.curve.split(",")], args.workers, args.reuse, family=args.scenario, learners=learners,
                 noise_seeds=args.noise_seeds)
    print(markdown(result))


if __name__ == "__main__":
    main()
