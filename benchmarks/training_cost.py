"""Time and accuracy of making training patterns and of training both network presets.

Two steps, each meant for its own process (so that its peak memory is its own):

    python benchmarks/training_cost.py patterns --dir D --json P.json [--trajectories N --configurations M
        --held-out-trajectories K --workers 2]
    python benchmarks/training_cost.py train --dir D --json T.json [--epochs-default 40 --epochs-paper 6]

``patterns`` makes the training set (``PatternConfig()`` unless the counts are given)
and its held-out set (:func:`cybhand_drake.learning.training.held_out_config`) and writes
them to D. ``train`` trains ``TrainingConfig()`` (the default, bilinear, Adam) and
``TrainingConfig.paper()`` (the paper's 18-50-50-12 MLP, SGD with momentum) on the
same set, each for at most the given number of epochs (the whole benchmark has a
ten-minute budget), and reports the seconds per epoch, the seconds the whole preset
would take at that rate, and the held-out relative error reached. The paper
reports "nearly up to three hours" of training.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from cybhand_drake.config import PatternConfig, TrainingConfig
from cybhand_drake.learning.patterns import generate_patterns, load_patterns
from cybhand_drake.learning.training import evaluate, held_out_config, train

__all__ = ["make_patterns", "train_presets", "PAPER_TRAIN_SECONDS"]

#: "the training process has indeed consumed nearly up to three hours" (section 5) [s].
PAPER_TRAIN_SECONDS = 3 * 3600.0


def make_patterns(folder: Path, config: PatternConfig, workers: int, held_out: PatternConfig | None = None) -> dict:
    """Make and save the training and held-out pattern sets; their sizes and wall times [s].

    Args:
        held_out: the held-out set; default :func:`held_out_config` of ``config``.
    """
    held_out = held_out or held_out_config(config)
    result = {"config": dataclasses.asdict(config), "held_out_config": dataclasses.asdict(held_out), "workers": workers}
    for name, cfg, seed in (("train", config, 0), ("held_out", held_out, 1)):
        start = time.perf_counter()
        patterns = generate_patterns(cfg, seed=seed, progress=False, workers=workers)
        result[f"{name}_seconds"] = time.perf_counter() - start
        result[f"{name}_patterns"] = len(patterns)
        patterns.save(folder / f"{name}.npz")
    return result


def train_presets(folder: Path, epochs: dict[str, int]) -> dict:
    """Train each preset for at most ``epochs[name]`` epochs on the saved patterns; time and accuracy."""
    train_set, held_out = load_patterns(folder / "train.npz"), load_patterns(folder / "held_out.npz")
    presets = {"default": TrainingConfig(), "paper": TrainingConfig.paper()}
    result = {}
    for name, preset in presets.items():
        capped = dataclasses.replace(preset, max_epochs=min(preset.max_epochs, epochs[name]))
        start = time.perf_counter()
        network = train(train_set, capped, seed=0, progress=False)
        seconds = time.perf_counter() - start
        per_epoch = network.metadata["train_seconds"] / network.metadata["epochs_run"]
        result[name] = {
            "architecture": preset.architecture,
            "hidden": list(preset.hidden),
            "optimiser": preset.optimiser,
            "train_patterns": network.metadata["train_patterns"],
            "epochs_run": network.metadata["epochs_run"],
            "preset_max_epochs": preset.max_epochs,
            "train_seconds": seconds,
            "seconds_per_epoch": per_epoch,
            "projected_preset_seconds": per_epoch * preset.max_epochs,
            "held_out_relative_error": evaluate(network, held_out)["relative_error"],
        }
    result["paper_reported_seconds"] = PAPER_TRAIN_SECONDS
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("step", choices=("patterns", "train"))
    parser.add_argument("--dir", required=True, help="folder of the pattern files")
    parser.add_argument("--json", required=True, help="where to write the results")
    parser.add_argument("--trajectories", type=int, default=PatternConfig.trajectories)
    parser.add_argument("--configurations", type=int, default=PatternConfig.configurations)
    parser.add_argument("--held-out-trajectories", type=int, help="default: held_out_config of the training set")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--epochs-default", type=int, default=40)
    parser.add_argument("--epochs-paper", type=int, default=6)
    args = parser.parse_args()
    folder = Path(args.dir)
    folder.mkdir(parents=True, exist_ok=True)
    if args.step == "patterns":
        config = PatternConfig(trajectories=args.trajectories, configurations=args.configurations)
        held_out = None
        if args.held_out_trajectories is not None:
            held_out = dataclasses.replace(held_out_config(config), trajectories=args.held_out_trajectories)
        result = make_patterns(folder, config, args.workers, held_out)
    else:
        result = train_presets(folder, {"default": args.epochs_default, "paper": args.epochs_paper})
    Path(args.json).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
