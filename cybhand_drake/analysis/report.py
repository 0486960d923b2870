"""The complete linear analysis of a scenario, as one summary and a folder of files.

Used by ``cybhand linearize``; everything it reports comes from
:mod:`cybhand_drake.analysis.linearize`, :mod:`cybhand_drake.analysis.stability` and
:mod:`cybhand_drake.analysis.grasp_quality`.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cybhand_drake.atomic import replacing, write_text
from cybhand_drake.config import ScenarioConfig
from cybhand_drake.analysis.grasp_quality import analyse_grasp
from cybhand_drake.analysis.linearize import LinearizationWarning, build_linearization_loop, find_operating_point, linearize
from cybhand_drake.analysis.stability import actuator_margins, analyse_stability, gain_sweep, pose_response

__all__ = ["analyse_scenario"]


def analyse_scenario(config: ScenarioConfig, *, settle_s: float = 0.3, sweep_kp: Sequence[float] | None = None,
                     sweep_kd: Sequence[float] | None = None, out_dir: str | Path | None = None,
                     margins: bool = True) -> dict:  # fmt: skip
    """Linearise the scenario's loop at rest and analyse it.

    Args:
        config: the scenario (its ``controller`` picks the mapper, its gains the PID).
        settle_s: settling time of the operating point [s].
        sweep_kp: the Kp grid of a Kp × Kd stability map [s⁻²]; None (or no ``sweep_kd``) skips the map.
        sweep_kd: its Kd grid [s⁻¹].
        out_dir: if given, write A, B, C, D (``linear_model.npz``), ``summary.json`` and
            the figures (``eigenvalues.png``, ``bode.png``, ``stability_map.png``).
        margins: also linearise from the actuators to compute their margins.

    Returns:
        the JSON-ready summary: controller, seed (the scenario's), stable, time_domain, spectral_radius, num_states,
        eigenvalues, wall_time_s, and the rest of the analysis.
    """
    start = time.perf_counter()
    loop = build_linearization_loop(config)
    op = find_operating_point(loop, settle_s)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LinearizationWarning)
        model = linearize(loop, operating_point=op)
    wall = time.perf_counter() - start
    report = analyse_stability(model)
    summary = {
        "controller": config.controller,
        "seed": config.seed,
        "stable": report.stable,
        "time_domain": model.time_domain,
        "dt_s": model.dt,
        "spectral_radius": report.spectral_radius,
        "spectral_radius_regulated": report.spectral_radius_regulated,
        "num_states": model.num_states,
        "num_neutral_modes": int(report.neutral.sum()),
        "max_neutral_rate_per_s": report.max_neutral_rate,
        "eigenvalues": [[float(v.real), float(v.imag)] for v in report.eigenvalues],
        "wall_time_s": wall,
        "linearization_wall_time_s": model.wall_time_s,
        "operating_point": {
            "settle_s": op.settle_s,
            "residual_inf_per_step": op.residual_norm,
            "is_equilibrium": model.is_equilibrium,
            "warning": str(caught[0].message) if caught else None,
        },
        "gains": {"kp": list(config.gains.kp), "kd": list(config.gains.kd), "ki": list(config.gains.ki)},
        "dominant_modes": [m.as_dict() for m in report.dominant_modes],
        "pose_response": pose_response(model),
    }
    hand = loop.hand
    plant_x = op.x[: hand.nq + hand.nv]
    summary["grasp"] = analyse_grasp(hand, hand.plant.CreateDefaultContext(), plant_x,
                                     squeeze_force=config.grasp.squeeze_force).as_dict()
    if margins:
        torque_model = linearize(loop, operating_point=op, input="joint_torque_disturbance", output="joint_torque")
        summary["actuator_margins"] = actuator_margins(torque_model)
    sweep = None
    if sweep_kp is not None and sweep_kd is not None:
        sweep = gain_sweep(config, sweep_kp, sweep_kd, operating_point=op)
        summary["gain_sweep"] = {
            "kp": sweep.kp.tolist(),
            "kd": sweep.kd.tolist(),
            "spectral_radius_regulated": sweep.spectral_radius.tolist(),
            "stable": sweep.stable.tolist(),
            "unstable_gains": sweep.unstable_gains(),
        }
    if out_dir is not None:
        from cybhand_drake.analysis.figures import plot_bode, plot_eigenvalues, plot_stability_map

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with replacing(out / "linear_model.npz") as tmp:
            np.savez(tmp, A=model.A, B=model.B, C=model.C, D=model.D, dt=model.dt,
                     x_operating_point=op.x, residual=op.residual, state_labels=np.array(model.state_labels),
                     input_labels=np.array(model.input_labels), output_labels=np.array(model.output_labels))
        plot_eigenvalues(report, model.dt, path=out / "eigenvalues.png")
        plot_bode(model, path=out / "bode.png")
        if sweep is not None:
            plot_stability_map(sweep, model.dt, default=(config.gains.kp[0], config.gains.kd[0]), path=out / "stability_map.png")
        write_text(out / "summary.json", json.dumps(summary, indent=2))
    return summary
