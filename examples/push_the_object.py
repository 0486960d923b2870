"""Push the held object and watch the loop pull it back: the paper's case with and without an external force.

``build_closed_loop(config, build=False)`` returns the loop before its diagram is built,
so a script can add systems of its own; ``add_object_push`` adds a force on the object's
centre of mass (in W) over a time window, on the plant's ``applied_spatial_force`` input.
The controller is not told: it sees the push only through the object's motion and the
fingertip forces. The two runs are deterministic, so their difference is the push's doing.

Run from the repository's root::

    python examples/push_the_object.py                       # 0.3 N along +y at 0.6 s for 0.2 s, 2 s in all
    python examples/push_the_object.py --force 0 0 -0.5 --duration 1.2
"""

import argparse

import numpy as np

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import add_object_push, build_closed_loop
from cybhand_drake.simulation import simulate


def main() -> int:
    parser = argparse.ArgumentParser(description="Compare the paper's case with and without a push on the object.")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s] (default 2)")
    parser.add_argument("--force", type=float, nargs=3, default=(0.0, 0.3, 0.0), metavar=("FX", "FY", "FZ"),
                        help="the push, in W [N] (default 0 0.3 0: about 60 %% of the 50 g sphere's weight)")  # fmt: skip
    parser.add_argument("--start", type=float, default=0.6, help="when the push starts [s] (default 0.6, after start-up)")
    parser.add_argument("--length", type=float, default=0.2, help="how long it lasts [s] (default 0.2)")
    args = parser.parse_args()

    config = ScenarioConfig()
    free = simulate(build_closed_loop(config), duration=args.duration)
    loop = build_closed_loop(config, build=False)
    add_object_push(loop, args.force, args.start, args.length)
    pushed = simulate(loop.build(), duration=args.duration)

    for name, result in (("without the push", free), ("with the push", pushed)):
        metrics = result.metrics  # after the start-up window settle_s
        print(f"{name}: {result.status}, max position error {1e6 * metrics['max_position_error_m']:.4f} µm, "
              f"fewest fingertips in contact {metrics['min_active_contacts']}")  # fmt: skip

    # What the push did: the pushed object's position less the free one's, sample by sample.
    columns = [f"p_WO_{a} [m]" for a in "xyz"]
    samples = min(len(free.logs), len(pushed.logs))  # a dropped object ends its run early
    dp = pushed.logs[columns].to_numpy()[:samples] - free.logs[columns].to_numpy()[:samples]
    direction = np.asarray(args.force) / np.linalg.norm(args.force)
    along = dp @ direction
    k = int(np.argmax(along))
    print(f"largest displacement along the force: {1e6 * along[k]:.4f} µm at t = {pushed.logs['t [s]'].iloc[k]:.3f} s")
    print(f"across the force, at that time: {1e6 * np.linalg.norm(dp[k] - along[k] * direction):.4f} µm")
    print(f"left at the end, t = {pushed.logs['t [s]'].iloc[samples - 1]:.3f} s: {1e6 * np.linalg.norm(dp[-1]):.4f} µm")
    return 0 if free.status == pushed.status == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
