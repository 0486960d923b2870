"""The paper's experiment on defaults: the closed loop, simulated, its tracking figures printed and saved.

The default scenario is the CYBHAND paper's case: four fingers hold a sphere, the object
follows the sinusoid of Fig. 4 for 5 s, and the analytic inverse Jacobian κ_h⁻¹Gᵀ maps
its desired motion to the joints. The errors leave out the first
``config.simulation.settle_s`` (0.5 s) of start-up.

Run from the repository's root (about a minute once the compiled kernels are cached)::

    python examples/simulate_paper_case.py                 # 5 s, into results/example
    python examples/simulate_paper_case.py --duration 1 --out /tmp/paper

The folder gets what ``cybhand simulate`` writes (logs.csv, logs.parquet, metrics.json,
config.yaml, environment.json) and the Fig. 4 analogues under figures/.
"""

import argparse

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.figures import save_figures
from cybhand_drake.simulation import simulate, write_results


def main() -> int:
    parser = argparse.ArgumentParser(description="Simulate the paper's case on defaults and save the results.")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (default 5, the paper's run)")
    parser.add_argument("--out", default="results/example", help="output folder (default results/example)")
    args = parser.parse_args()

    config = ScenarioConfig()  # every setting at its default: the paper's case
    loop = build_closed_loop(config)  # the Drake diagram, with handles to its parts (plant, controller, loggers, ...)
    result = simulate(loop, duration=args.duration)

    metrics = result.metrics  # SI units; None where the run ended before settle_s
    print(f"status: {result.status} {result.message}".rstrip())
    if metrics["rms_position_error_m"] is not None:
        print(f"RMS position error: {1e6 * metrics['rms_position_error_m']:.7f} µm")
        print(f"max position error: {1e6 * metrics['max_position_error_m']:.4f} µm")
        print(f"RMS orientation error: {1e6 * metrics['rms_orientation_error_rad']:.4f} µrad")
    print(f"fingertips in contact (fewest): {metrics['min_active_contacts']}")
    print(f"friction ratio f_t / (mu f_n) (largest): {metrics['max_friction_ratio']:.3f}")

    out = write_results(result, loop, args.out)
    save_figures(result.logs, out / "figures", mu=loop.hand.geometry.mu, settle_s=config.simulation.settle_s)
    print(f"wrote {out}")
    return 0 if result.status == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
