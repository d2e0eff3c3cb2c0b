"""`bmpuppet bench --training`: train a model again from scratch with the configuration it
records, time it against the 10-minute target, and compare: the same machine gives the same
weights, bit for bit; another CPU rounds its float kernels differently, so the weights differ in
their last bits and every check of the evaluation must pass all the same (`verdict_ok`). With
`--fresh`, time what `bmpuppet train --data SET --jobs N` does on any gait set instead."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from bmpuppet.errors import InputError
from bmpuppet.motion.gaitset import load_gaitset
from bmpuppet.network.evaluation import evaluate
from bmpuppet.network.model import WEIGHT_NAMES, load_model_and_gaitset
from bmpuppet.network.training.config import TrainConfig
from bmpuppet.network.training.seeds import describe_seeds, train_seeds
from bmpuppet.network.training.train import train

TRAINING_TARGET_S = 600.0
# What a model recorded before each of these fields existed was trained with: checkpoints not
# averaged, a filter and a generator that did not keep the gaits' reach.
FIELDS_ADDED = {"average_decay": 0.0, "filter_clean_weight": 0.0, "filter_reach_weight": 0.0, "reach_weight": 0.0}


def training(model_path: Path, data_path: Path) -> dict:
    """Train from scratch with the configuration a model file records, on the gait set it
    names: wall time against the 10-minute target, and whether the weights come out the same."""
    model, gaitset = load_model_and_gaitset(model_path, data_path)
    recorded = model.metadata.get("config")
    if not isinstance(recorded, dict):
        raise InputError(f"{model_path} records no training configuration to repeat")
    if model.metadata.get("started_from_gaits") is not None:
        raise InputError(f"{model_path} was trained --from another model; bench --training repeats trainings "
                         "from scratch only")
    try:
        config = TrainConfig(**{**FIELDS_ADDED, **recorded})
    except TypeError:
        raise InputError(f"{model_path} was trained with options this version does not have") from None
    started = time.monotonic()
    result = train(model.gait_names, gaitset.cycles, gaitset.fps, config)
    seconds = time.monotonic() - started
    difference = max(float(np.max(np.abs(getattr(result.model, name) - getattr(model, name))))
                     for name in WEIGHT_NAMES)
    failing = [] if result.targets_met else [name for name, ok in evaluate(
        result.model, gaitset.cycles, timed=False).checks().items() if not ok]
    return {"seconds": seconds, "target_s": TRAINING_TARGET_S, "of_target": seconds / TRAINING_TARGET_S,
            "epochs": len(result.history), "targets_met": result.targets_met, "threads": config.threads,
            "interrupted": result.interrupted, "same_weights": difference == 0.0,
            "largest_weight_difference": difference, "failing_checks": failing}


def fresh_training(data_path: Path, jobs: int, config: TrainConfig) -> dict:
    """Train on a gait set with `jobs` seeds from config.seed, in memory, as `bmpuppet train`
    would: wall time against the 10-minute target, and which seed passed when."""
    gaitset = load_gaitset(data_path)
    started = time.monotonic()
    kept = train_seeds(gaitset.names, gaitset.cycles, gaitset.fps, config, jobs)
    seconds = time.monotonic() - started
    record = kept.result.model.metadata["seeds"]
    return {"seconds": seconds, "target_s": TRAINING_TARGET_S, "of_target": seconds / TRAINING_TARGET_S,
            "gaits": list(gaitset.names), "jobs": jobs, "seeds": record, "targets_met": kept.result.targets_met,
            "epochs": len(kept.result.history), "interrupted": kept.result.interrupted}


def _outcome(run: dict) -> str:
    met = "every evaluation check passed" if run["targets_met"] else "no checkpoint passed every check"
    return f"interrupted by Ctrl-C, {met} so far" if run["interrupted"] else met


def format_fresh(results: dict) -> str:
    """The fresh training benchmark: the machine, the wall time and one line per seed."""
    machine, run = results["machine"], results["fresh_training"]
    met = _outcome(run)
    return "\n".join([
        f"machine: {machine['cpus']} CPUs, load {machine['load_1min']:.2f}",
        f"training {len(run['gaits'])} gaits ({', '.join(run['gaits'])}) from scratch, {run['jobs']} seed(s) side by "
        f"side: {run['seconds']:.1f} s wall, {met} -> {run['of_target']:.0%} of the "
        f"{run['target_s'] / 60:.0f}-minute target",
        *describe_seeds(run["seeds"]),
    ])


def verdict_ok(run: dict) -> bool:
    """A repeated training is as good as the file when every check passes: the same weights or
    not (another CPU's rounding changes the bits, never the verdict)."""
    return run["targets_met"] and not run["interrupted"]


def format_training(results: dict) -> str:
    """The training benchmark as two lines."""
    machine, run = results["machine"], results["training"]
    met = _outcome(run)
    differ = f"weights differ from the model file's by up to {run['largest_weight_difference']:.3g}"
    if run["same_weights"]:
        same = "the same weights as the model file"
    elif verdict_ok(run):
        same = f"{differ}, every check passes"
    else:
        same = f"{differ}, and checks fail: {', '.join(run['failing_checks']) or 'interrupted before a check'}"
    return "\n".join([
        f"machine: {machine['cpus']} CPUs, load {machine['load_1min']:.2f}",
        f"training from scratch, {run['threads']} torch thread(s): {run['seconds']:.1f} s, {run['epochs']} epochs, "
        f"{met} -> {run['of_target']:.0%} of the {run['target_s'] / 60:.0f}-minute target; {same}",
    ])
