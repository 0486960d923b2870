"""The ``cybhand`` command line: a thin layer over the library.

Every error a user can cause is reported as one line on stderr with exit status 2;
a simulation that drops the object exits with status 3 after writing its logs.
"""

from __future__ import annotations

import argparse
import json
import sys

from cybhand_drake.config import PAPER_AMPLITUDE, ScenarioConfig, load_scenario
from cybhand_drake.errors import CybhandError

__all__ = ["main"]

EXIT_USAGE = 2
EXIT_FAILED_RUN = 3


def _scenario(args) -> ScenarioConfig:
    """The scenario: a config file if given, with command-line options on top."""
    base = load_scenario(args.config).to_dict() if args.config else ScenarioConfig().to_dict()
    if args.controller is not None:
        base["controller"] = args.controller
    overrides = {
        ("trajectory", "amplitude"): args.amplitude,
        ("trajectory", "period"): args.period,
        ("simulation", "duration"): args.duration,
        ("grasp", "object"): args.object,
        ("plant", "time_step"): args.time_step,
        ("gains", "kp"): args.kp,
        ("gains", "kd"): args.kd,
        ("gains", "ki"): args.ki,
    }
    for (section, key), value in overrides.items():
        if value is not None:
            base[section][key] = list(value) if isinstance(value, list) else value
    return ScenarioConfig.from_dict(base)


def _gains(text: str):
    values = [float(v) for v in text.split(",")]
    return values * 6 if len(values) == 1 else values


def _simulate(args) -> int:
    from cybhand_drake.diagram import build_closed_loop
    from cybhand_drake.simulation import check_trajectory, simulate, write_results

    config = _scenario(args)
    loop = build_closed_loop(config)
    check_trajectory(loop, config.simulation.duration)

    def progress(t, end):
        if not args.quiet and int(t * 100) % 50 == 0:
            print(f"\rsimulating {t:5.2f} / {end:.2f} s", end="", file=sys.stderr, flush=True)

    result = simulate(loop, progress=progress)
    if not args.quiet:
        print(file=sys.stderr)
    write_results(result, loop, args.out)
    print(json.dumps(result.metrics, indent=2))
    if result.status != "ok":
        print(f"cybhand: {result.status}: {result.message} (logs so far in {args.out})", file=sys.stderr)
        return EXIT_FAILED_RUN
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cybhand", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    sim = commands.add_parser("simulate", help="simulate the closed loop and write logs and metrics")
    sim.add_argument("--config", help="scenario YAML/JSON file (command-line options override it)")
    sim.add_argument("--controller", choices=("analytic", "dls"), help="inverse-Jacobian mapper (default analytic)")
    sim.add_argument(
        "--amplitude",
        nargs=6,
        type=float,
        metavar=("AX", "AY", "AZ", "AROLL", "APITCH", "AYAW"),
        help=f"sinusoid amplitudes [m, m, m, rad, rad, rad] (default {list(PAPER_AMPLITUDE)})",
    )
    sim.add_argument("--period", type=float, help="sinusoid period [s] (default 5)")
    sim.add_argument("--duration", type=float, help="simulated time [s] (default 5)")
    sim.add_argument("--object", help="object name (sphere, box) or an SDF path")
    sim.add_argument("--time-step", type=float, help="plant time step [s] (default 0.001)")
    sim.add_argument("--kp", type=_gains, help="Kp [1/s^2], one value or six comma-separated")
    sim.add_argument("--kd", type=_gains, help="Kd [1/s], one value or six comma-separated")
    sim.add_argument("--ki", type=_gains, help="Ki [1/s^3], one value or six comma-separated")
    sim.add_argument("--out", default="results/simulate", help="output folder (default results/simulate)")
    sim.add_argument("--quiet", action="store_true", help="no progress on stderr")
    sim.set_defaults(run=_simulate)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``cybhand`` console script."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except CybhandError as err:
        print(f"cybhand: error: {err}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
