"""Linearise the closed loop about the held grasp and read its stability.

The loop is discrete (plant and controller step together), so ``linearize``
differentiates one step exactly (AutoDiffXd through contact, mapper and controller) about
an operating point: the state after holding the rest pose for ``--settle`` seconds. Its
eigenvalues λ are per step; |λ| < 1 is a decaying mode. Modes with |ln λ| / dt below
a threshold are neutral (the grasp can sit anywhere along them) and left out of the
regulated spectral radius that decides the verdict. ``cybhand linearize`` does the same
and more (grasp analysis, actuator margins, a gain map, figures).

Run from the repository's root::

    python examples/linearise.py                        # the paper's case
    python examples/linearise.py --scenario realistic   # sensing and actuation delays as states
"""

import argparse
import warnings

from cybhand_drake.analysis.linearize import LinearizationWarning, build_linearization_loop, find_operating_point, linearize
from cybhand_drake.analysis.stability import analyse_stability
from cybhand_drake.config import ScenarioConfig
from cybhand_drake.scenarios import resolve_scenario


def main() -> int:
    parser = argparse.ArgumentParser(description="Linearise the closed loop at rest and print its stability.")
    parser.add_argument("--scenario", help="a shipped scenario (cybhand scenarios) or a scenario file (default: the paper's case)")
    parser.add_argument("--settle", type=float, default=0.3, help="how long the grasp is held before linearising [s] (default 0.3)")
    args = parser.parse_args()

    config = resolve_scenario(args.scenario) if args.scenario else ScenarioConfig()
    loop = build_linearization_loop(config)  # the loop held at its rest pose, with inputs to linearise from
    op = find_operating_point(loop, args.settle)
    with warnings.catch_warnings(record=True) as caught:
        # A held grasp that still creeps is not an equilibrium; the model is still the step's derivative there.
        warnings.simplefilter("always", LinearizationWarning)
        model = linearize(loop, operating_point=op)
    report = analyse_stability(model)

    print(f"{model.num_states} states, discrete, dt {model.dt:g} s; operating point residual {op.residual_norm:.2e} per step")
    for warning in caught:
        print(f"warning: {warning.message}")
    print(f"verdict: {'stable' if report.stable else 'UNSTABLE'}")
    print(f"regulated spectral radius: {report.spectral_radius_regulated:.8f} ({int(report.neutral.sum())} neutral modes left out)")
    print("slowest regulated modes (rate [1/s], frequency [Hz], the states that take part most):")
    for mode in report.dominant_modes[:3]:
        states = ", ".join(name for name, _ in mode.states[:2])
        print(f"  {mode.rate:+.4f} 1/s, {mode.frequency_hz:.3f} Hz: {states}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
