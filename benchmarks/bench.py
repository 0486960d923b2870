"""All cost benchmarks in one run: bench-results/bench.json and bench-results/bench.md.

Each part runs in its own process (one thread per numerical library, so the
figures do not depend on how busy the other core is with thread spinning), and
each process's peak resident memory is recorded:

1. per control step and batched (``step_costs.py``);
2. the 5 s paper scenario with each controller against the plant alone (``closed_loop.py``);
3. making the training patterns and training both presets (``training_cost.py``);
4. one ``cybhand simulate`` run of the paper scenario, for its peak memory;
5. a study's throughput on 1 and 2 Dask workers and its per-run overhead (``sweep_cost.py``).

    python benchmarks/bench.py [--out bench-results] [--quick]

``--quick`` shrinks every size (repeats, durations, patterns, epochs) to check that
the code runs; its figures mean nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

from common import run_child
from cybhand_drake.simulation import environment

__all__ = ["SIZES", "run", "markdown"]

HERE = Path(__file__).resolve().parent

#: Sizes of a full run and of a quick one.
SIZES = {
    "full": dict(step_duration=0.5, step_repeats=15, step_number=200, batch=4096, sim_repeats=3, sim_duration=5.0,
                 trajectories=120, configurations=10000, held_out_trajectories=24, workers=2,
                 epochs_default=40, epochs_paper=6, memory_duration=5.0, sweep_runs=8, sweep_duration=1.0, sweep_repeats=3),
    "quick": dict(step_duration=0.02, step_repeats=3, step_number=5, batch=64, sim_repeats=1, sim_duration=0.02,
                  trajectories=0, configurations=60, held_out_trajectories=1, workers=1,
                  epochs_default=1, epochs_paper=1, memory_duration=0.02, sweep_runs=2, sweep_duration=0.02, sweep_repeats=1),
}  # fmt: skip


def run(out: Path, sizes: dict) -> dict:
    """Run every part and return the results (also written to ``out/bench.json``)."""
    out.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        steps, steps_rss, _ = run_child(
            [str(HERE / "step_costs.py"), "--duration", str(sizes["step_duration"]), "--repeats", str(sizes["step_repeats"]), "--number", str(sizes["step_number"]),
             "--batch", str(sizes["batch"]), "--json", str(tmp / "steps.json")], tmp / "steps.json",
        )  # fmt: skip
        simulation, simulation_rss, _ = run_child(
            [str(HERE / "closed_loop.py"), "--repeats", str(sizes["sim_repeats"]), "--duration", str(sizes["sim_duration"]),
             "--json", str(tmp / "simulation.json")], tmp / "simulation.json",
        )  # fmt: skip
        patterns, patterns_rss, _ = run_child(
            [str(HERE / "training_cost.py"), "patterns", "--dir", str(tmp / "patterns"), "--json", str(tmp / "patterns.json"),
             "--trajectories", str(sizes["trajectories"]), "--configurations", str(sizes["configurations"]),
             "--held-out-trajectories", str(sizes["held_out_trajectories"]), "--workers", str(sizes["workers"])],
            tmp / "patterns.json",
        )  # fmt: skip
        training, training_rss, _ = run_child(
            [str(HERE / "training_cost.py"), "train", "--dir", str(tmp / "patterns"), "--json", str(tmp / "training.json"),
             "--epochs-default", str(sizes["epochs_default"]), "--epochs-paper", str(sizes["epochs_paper"])],
            tmp / "training.json",
        )  # fmt: skip
        _, run_rss, run_wall = run_child(
            ["-m", "cybhand_drake.cli", "simulate", "--duration", str(sizes["memory_duration"]), "--settle", "0",
             "--out", str(tmp / "run")],
            tmp / "run" / "metrics.json",
        )
        sweep, sweep_rss, _ = run_child(
            [str(HERE / "sweep_cost.py"), "--runs", str(sizes["sweep_runs"]), "--duration", str(sizes["sweep_duration"]),
             "--repeats", str(sizes["sweep_repeats"]), "--json", str(tmp / "sweep.json")], tmp / "sweep.json",
        )  # fmt: skip
    step = steps["step_us"]
    result = {
        "analytic_step_us": step["analytic"]["median"],
        "analytic_drake_step_us": step["analytic_drake"]["median"],
        "analytic_kernel_us": step["analytic_kernel"]["median"],
        "neural_kernel_us": step["neural_kernel"]["median"],
        "neural_kernel_paper_mlp_us": step["neural_kernel_paper_mlp"]["median"],
        "neural_over_analytic_kernel": step["neural_kernel"]["median"] / step["analytic_kernel"]["median"],
        "dls_step_us": step["dls"]["median"],
        "neural_step_us": step["neural"]["median"],
        "neural_torch_step_us": step["neural_torch"]["median"],
        "neural_over_analytic_step": step["neural"]["median"] / step["analytic"]["median"],
        "controller_step_us_analytic": step["controller_analytic"]["median"],
        "controller_step_us_dls": step["controller_dls"]["median"],
        "controller_step_us_neural": step["controller_neural"]["median"],
        "batched_neural_us_per_sample": steps["batched"]["neural_numpy_us_per_sample"]["median"],
        "batched_neural_torch_us_per_sample": steps["batched"]["neural_torch_us_per_sample"]["median"],
        "batched_analytic_solve_us_per_sample": steps["batched"]["analytic_solve_us_per_sample"]["median"],
        "plant_only_step_us": simulation["step_us"]["plant_zero_torque"],
        **{f"closed_loop_step_us_{c}": simulation["step_us"][f"closed_loop_{c}"] for c in ("analytic", "dls", "neural")},
        **{f"closed_loop_over_plant_only_{c}": simulation[f"closed_loop_over_plant_only_{c}"] for c in ("analytic", "dls", "neural")},
        **{f"closed_loop_over_holding_plant_{c}": simulation[f"closed_loop_over_holding_plant_{c}"] for c in ("analytic", "dls", "neural")},
        **{f"closed_loop_over_replayed_plant_{c}": simulation[f"closed_loop_over_replayed_plant_{c}"] for c in ("analytic", "dls", "neural")},
        "python_floor_over_plant_only": simulation["python_floor_over_plant_only"],
        "closed_loop_python_systems_per_step": simulation["python_callbacks"]["closed_loop_analytic"]["per_step"],
        "realistic_over_ideal_step": simulation["realistic_over_ideal_step"],
        "python_callbacks_per_step_realistic": simulation["python_callbacks_per_step_realistic"],
        **{f"python_callbacks_per_step_{c}": simulation["python_callbacks"][f"closed_loop_{c}"]["per_step"] for c in ("analytic", "dls", "neural")},
        "real_time_factor_plant_only": simulation["real_time_factor"]["plant_zero_torque"],
        "real_time_factor_analytic": simulation["real_time_factor"]["closed_loop_analytic"],
        "real_time_factor_neural": simulation["real_time_factor"]["closed_loop_neural"],
        "pattern_seconds": patterns["train_seconds"] + patterns["held_out_seconds"],
        "train_seconds": training["default"]["train_seconds"],
        "train_seconds_paper": training["paper"]["train_seconds"],
        "projected_train_seconds_default": training["default"]["projected_preset_seconds"],
        "projected_train_seconds_paper": training["paper"]["projected_preset_seconds"],
        "peak_rss_mb_simulation": run_rss,
        **{key: sweep[key] for key in ("sweep_runs_per_hour_per_worker", "sweep_scaling_efficiency_2_workers", "sweep_overhead_s_per_run",
                                       "plain_process_scaling_efficiency_2")},
        "peak_rss_mb_training": training_rss,
        "details": {
            "step_costs": steps,
            "simulation": simulation,
            "patterns": patterns,
            "training": training,
            "simulate_run": {"duration_s": sizes["memory_duration"], "wall_s": run_wall},
            "sweep": sweep,
            "peak_rss_mb": {"step_costs": steps_rss, "simulation_benchmark": simulation_rss, "patterns": patterns_rss,
                            "training": training_rss, "simulate_run": run_rss, "sweep_driver": sweep_rss},
        },  # fmt: skip
        "sizes": sizes,
        "bench_seconds": time.perf_counter() - start,
        "load_average_1min": {"before": load_before[0], "after": os.getloadavg()[0]},
        "cpu_count": os.cpu_count(),
        "environment": environment(),
    }
    (out / "bench.json").write_text(json.dumps(result, indent=2))
    (out / "bench.md").write_text(markdown(result))
    return result


def _us(summary: dict) -> str:
    return f"{summary['median']:.0f} ({summary['q1']:.0f}–{summary['q3']:.0f})"


def markdown(result: dict) -> str:
    """The tables of a result of :func:`run`, with machine and package versions."""
    d = result["details"]
    step = d["step_costs"]["step_us"]
    batched = d["step_costs"]["batched"]
    sim = d["simulation"]
    training = d["training"]
    env = result["environment"]
    packages = ", ".join(f"{k} {v}" for k, v in env["packages"].items() if v)
    lines = [
        f"Python {env['python']} on {env['platform']}, {result['cpu_count']} CPUs, 1-min load "
        f"{result['load_average_1min']['before']:.1f} before / {result['load_average_1min']['after']:.1f} after; {packages}.",
        "",
        f"Per control step, batch 1, {d['step_costs']['configurations']} states of the paper run "
        "(median µs, interquartile range):",
        "",
        "| step | µs |",
        "|---|---|",
        f"| analytic mapper, compiled: kinematics + Jacobians + exact solve | {_us(step['analytic'])} |",
        f"| same N and b through Drake's kinematics from Python + numpy solves | {_us(step['analytic_drake'])} |",
        f"| damped least squares mapper, compiled (σ_min per finger) | {_us(step['dls'])} |",
        f"| neural mapper, compiled layers (N and b) | {_us(step['neural'])} |",
        f"| bare computation: analytic kernel from the state (no ports) | {_us(step['analytic_kernel'])} |",
        f"| bare computation: shipped network's `joint_map` (no ports) | {_us(step['neural_kernel'])} |",
        f"| bare computation: paper-sized MLP 18-50-50-12 `joint_map` | {_us(step['neural_kernel_paper_mlp'])} |",
        f"| same network in torch, inference mode (N and b) | {_us(step['neural_torch'])} |",
        f"| same in torch, forward pass only (N) | {_us(step['neural_torch_forward'])} |",
        f"| controller step, analytic mapper | {_us(step['controller_analytic'])} |",
        f"| controller step, damped least squares | {_us(step['controller_dls'])} |",
        f"| controller step, neural mapper | {_us(step['controller_neural'])} |",
        "",
        f"Neural / analytic mapper step: {result['neural_over_analytic_step']:.2f} through the systems, "
        f"{result['neural_over_analytic_kernel']:.2f} for the bare computations.",
        "",
        f"Batched N over {batched['batch']} configurations (µs per sample):",
        "",
        "| computation | µs/sample |",
        "|---|---|",
        f"| network, numpy `Network.joint_maps` (batched numpy, not compiled) | {batched['neural_numpy_us_per_sample']['median']:.2f} |",
        f"| network, torch forward | {batched['neural_torch_us_per_sample']['median']:.2f} |",
        f"| κ_h⁻¹Gᵀ, one vectorised solve (Jacobians given) | {batched['analytic_solve_us_per_sample']['median']:.2f} |",
        f"| Drake contacts + Jacobians that feed it (per sample, not batched) | {batched['analytic_kinematics_us_per_sample']['median']:.0f} |",
        "",
        f"Simulation, {sim['duration_s']:g} s of the paper scenario, median of {sim['repeats']}:",
        "",
        "| case | wall [s] | × real time | µs per 1 ms step | / plant alone |",
        "|---|---|---|---|---|",
    ]
    plant = sim["wall_time_s"]["plant_zero_torque"]["median"]
    for name, wall in sim["wall_time_s"].items():
        lines.append(
            f"| {name.replace('_', ' ')} | {wall['median']:.2f} | {sim['real_time_factor'][name]:.2f} | "
            f"{sim['step_us'][name]:.0f} | {wall['median'] / plant:.1f} |"
        )
    patterns = d["patterns"]
    lines += [
        "",
        f"Training ({patterns['train_patterns']} + {patterns['held_out_patterns']} held-out patterns made in "
        f"{result['pattern_seconds']:.0f} s by {patterns['workers']} worker process(es); training on one thread; paper: about "
        f"{training['paper_reported_seconds'] / 3600:.0f} h):",
        "",
        "| network | epochs run | s | s/epoch | whole preset at that rate [s] | held-out relative error |",
        "|---|---|---|---|---|---|",
    ]
    for name, t in ((k, training[k]) for k in ("default", "paper")):
        lines.append(
            f"| {name}: {t['architecture']} {'-'.join(map(str, t['hidden']))}, {t['optimiser']} | {t['epochs_run']} of "
            f"{t['preset_max_epochs']} | {t['train_seconds']:.0f} | {t['seconds_per_epoch']:.2f} | "
            f"{t['projected_preset_seconds']:.0f} | {t['held_out_relative_error']:.4f} |"
        )
    lines += [
        "",
        f"Peak resident memory: `cybhand simulate` of {d['simulate_run']['duration_s']:g} s "
        f"{result['peak_rss_mb_simulation']:.0f} MB; training both presets {result['peak_rss_mb_training']:.0f} MB; "
        f"pattern generation {d['peak_rss_mb']['patterns']:.0f} MB (main process). Whole benchmark: "
        f"{result['bench_seconds'] / 60:.1f} min.",
        "",
        f"Studies on Dask (`sweep_cost.py`): {d['sweep']['runs']} runs of {d['sweep']['duration_s']:g} s of the paper "
        f"scenario per batch, warm workers, median of {d['sweep']['repeats']} batches:",
        "",
        "| figure | value |",
        "|---|---|",
        f"| runs per hour per worker (1 worker) | {result['sweep_runs_per_hour_per_worker']:.0f} |",
        f"| scaling efficiency, 1 → 2 workers | {result['sweep_scaling_efficiency_2_workers']:.2f} |",
        f"| same batches in plain processes, 1 → 2 (what the machine gives) | {result['plain_process_scaling_efficiency_2']:.2f} |",
        f"| per-run overhead (run wall time − simulator stepping) [s] | {result['sweep_overhead_s_per_run']:.3f} |",
        f"| simulator stepping per run [s] | {d['sweep']['stepping_s_per_run']:.3f} |",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench-results")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks that the code runs")
    args = parser.parse_args()
    result = run(Path(args.out), SIZES["quick" if args.quick else "full"])
    print((Path(args.out) / "bench.md").read_text())
    bad = [k for k, v in result.items() if isinstance(v, float) and not math.isfinite(v)]
    if bad:
        raise SystemExit(f"non-finite results: {bad}")


if __name__ == "__main__":
    main()
