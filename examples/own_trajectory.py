"""A trajectory of your own: the object through a few poses instead of the paper's sinusoid.

A pose is u = (p_WO [m], roll, pitch, yaw [rad]) of the object in the world (palm) frame W.
The grasp is planned with the object at rest at ``rest_position(config)``, so the
path starts and ends there. The controller feeds the desired acceleration forward, so the
path is a cubic spline with continuous second derivatives, at rest at both ends; any Drake
``Trajectory`` of six rows will do, wrapped in ``TrajectoryReference``.

Run from the repository's root::

    python examples/own_trajectory.py                  # the whole 4 s path
    python examples/own_trajectory.py --duration 1.5   # its first 1.5 s
"""

import argparse

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cybhand_drake.config import ScenarioConfig
from cybhand_drake.diagram import build_closed_loop, rest_position
from cybhand_drake.simulation import check_trajectory, simulate
from cybhand_drake.systems.trajectory import TrajectoryReference

#: Waypoints as offsets from the rest pose: x, y, z [m], roll, pitch, yaw [rad], one every second.
OFFSETS = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.003, 0.0, 0.004, 0.0, 0.0, 0.0],
    [0.003, -0.005, 0.004, 0.0, 0.0, 0.04],
    [0.0, -0.005, 0.0, -0.04, 0.03, 0.04],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
])  # fmt: skip
SECONDS_PER_SEGMENT = 1.0


def main() -> int:
    parser = argparse.ArgumentParser(description="Track a spline through a few object poses.")
    length = SECONDS_PER_SEGMENT * (len(OFFSETS) - 1)
    parser.add_argument("--duration", type=float, default=length, help=f"simulated time [s] (default {length:g}, the whole path)")
    args = parser.parse_args()

    config = ScenarioConfig()
    u_rest = np.r_[rest_position(config), 0.0, 0.0, 0.0]
    breaks = SECONDS_PER_SEGMENT * np.arange(len(OFFSETS))  # [s]
    path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(breaks, (u_rest + OFFSETS).T, np.zeros(6), np.zeros(6))
    loop = build_closed_loop(config, reference=TrajectoryReference(path))

    # Before simulating: can every finger follow the path with its contact fixed on the object?
    sigma = check_trajectory(loop, length)  # raises GraspError naming the first time one cannot
    print(f"smallest finger singular value along the path: {1e3 * sigma.min():.1f} mm/rad")

    result = simulate(loop, duration=args.duration)
    logs = result.logs
    p = logs[[f"p_WO_{a} [m]" for a in "xyz"]].to_numpy()
    p_desired = logs[[f"p_WO_{a}_desired [m]" for a in "xyz"]].to_numpy()
    print(f"status: {result.status} {result.message}".rstrip())
    print(f"travelled: {1e3 * np.linalg.norm(p - p[0], axis=1).max():.4f} mm "
          f"(desired {1e3 * np.linalg.norm(p_desired - p_desired[0], axis=1).max():.4f} mm)")  # fmt: skip
    metrics = result.metrics  # errors after the start-up window settle_s; None for a shorter run
    if metrics["rms_position_error_m"] is not None:
        print(f"RMS position error: {1e6 * metrics['rms_position_error_m']:.4f} µm")
        print(f"max position error: {1e6 * metrics['max_position_error_m']:.4f} µm")
        print(f"max orientation error: {1e6 * metrics['max_orientation_error_rad']:.4f} µrad")
    return 0 if result.status == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
