"""Training the transition filter, then the generator to oscillate every gait as an attractor.

The generator is trained by backpropagation through time, free-running over several cycles,
with the paper's adaptive goal: a gait whose error is above the current goal is trained at full
weight, one that meets it only keeps its place, and once every gait meets the goal the goal
tightens, until it reaches the final goal (0.001 in [-1, 1] units). Each run of a gait starts
either from the rest state, from a hidden state that another gait passes through (every phase
of every other gait's current cycle), from a perturbed state of its own cycle, or where its
long free run got to in the previous epoch (so the cycle it keeps after thousands of frames is
trained too, not only its first cycles), and is scored only after a grace period, against the
target cycle at its best phase. Runs from other states are also scored against the gait's own
long-run cycle, so that a gait has one attractor and not several near the data. No target is
ever given for the frames between gaits: the transitions stay emergent, as in the paper.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from bmpuppet.errors import InputError
from bmpuppet.network.model import Model, coordinate_range, gaitset_digest
from bmpuppet.network.training.body import BodyLimits
from bmpuppet.network.training.config import EpochReport, TrainConfig, TrainResult
from bmpuppet.network.training.filter import train_filter
from bmpuppet.network.training.generator import GeneratorTrainer
from bmpuppet.network.training.optim import snapshot
from bmpuppet.network.training.start import check_start, start_range

__all__ = ["EpochReport", "TrainConfig", "TrainResult", "gaitset_digest", "loss_curve_path", "train"]

FILTER_SEED_OFFSET = 7919  # the filter draws its noise from its own stream, apart from the generator's


def seed_everything(seed: int, threads: int):
    """Seed numpy and torch, fix the thread count and ask torch for deterministic kernels."""
    import torch

    torch.manual_seed(seed)
    np.random.seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    generator = torch.Generator().manual_seed(seed)
    return generator


def _check(net, filt, names: Sequence[str], cycles: Mapping[str, np.ndarray], fps: float,
           lo: np.ndarray, hi: np.ndarray, config: TrainConfig):
    """The evaluation of the current weights (with a shorter stability run), as far as its
    score, foundation ratio and switches need it."""
    from bmpuppet.network.evaluation import evaluate_checkpoint
    from bmpuppet.network.nets import model_from_modules

    model = model_from_modules(net, filt, names, fps, lo, hi)
    return evaluate_checkpoint(model, cycles, config.check_frames)


def train(names: Sequence[str], cycles: Mapping[str, np.ndarray], fps: float, config: TrainConfig,
          on_epoch: Callable[[EpochReport], None] | None = None,
          extra_metadata: Mapping[str, object] | None = None, start: Model | None = None) -> TrainResult:
    """Train generator and filter on the named cycles ((frames, 15, 2) metres each), from the
    weights of `start` when given (start.py says how its gaits map to these).

    numpy's BLAS, which runs the evaluation of each checkpoint, gets as many threads as torch:
    left at its default of one thread a core, it spends more time waiting on the cores that
    other trainings (or other seeds) hold than computing; its threads split the rows of a
    product, not its sums, so the numbers are the same.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=config.threads, user_api="blas"):
        return _train(names, cycles, fps, config, on_epoch, extra_metadata, start)


def _train(names: Sequence[str], cycles: Mapping[str, np.ndarray], fps: float, config: TrainConfig,
           on_epoch: Callable[[EpochReport], None] | None,
           extra_metadata: Mapping[str, object] | None, start: Model | None) -> TrainResult:
    """The training itself (see train).

    A generator whose gaits have not all met the first goal after restart_epochs has lost a gait
    to a fixed point (the others oscillate, that one stays flat) and is drawn afresh from the
    seed's stream, so the result still depends on the seed alone; the epochs go on counting (not
    when training from a model: its weights are the point).
    With blend_runs, the blend stage starts at the first full evaluation (near the final goal).
    Stops when a checkpoint passes every check of the evaluation, without a blend stage
    (blend_runs 0) when one passes every gait and switch check, at the end of the blend stage
    (blend_epochs after its start), `polish_epochs` after every gait meets the final goal, at
    `max_epochs`, at `max_seconds` (which makes the result depend on the machine's speed), or
    on Ctrl-C or a stop signal (KeyboardInterrupt, in the filter's training too); in every case
    the result holds the checkpoint with the best evaluation score, or without one the weights
    with the lowest worst-run error.
    """
    import torch

    from bmpuppet.network.nets import model_from_modules

    config.check()
    if not names:
        raise InputError("the gait set holds no gaits")
    if start is not None:
        check_start(start, config)
    started = time.monotonic()
    rng = seed_everything(config.seed, config.threads)
    lo, hi = coordinate_range(cycles[n] for n in names)
    if start is not None:
        lo, hi = start_range(start, lo, hi)

    targets = [2.0 * (np.asarray(cycles[n], dtype=np.float64).reshape(len(cycles[n]), -1) - lo) / (hi - lo) - 1.0
               for n in names]
    body = BodyLimits([cycles[n] for n in names], lo, hi, config)
    filt, interrupted = train_filter(np.concatenate(targets), config,
                                     torch.Generator().manual_seed(config.seed + FILTER_SEED_OFFSET), body, start)
    trainer = GeneratorTrainer(names, targets, body, filt, config, rng, start)
    result = TrainResult(model=None, interrupted=interrupted)  # type: ignore[arg-type]
    polish_left = config.polish_epochs
    blend_left, blend_stage_epoch, foundation_met = config.blend_epochs, None, False
    epoch = started_epoch = restarts = 0
    checked: tuple[float, dict | None, int | None] = (float("inf"), None, None)  # score, weights, epoch
    try:
        while not result.interrupted and epoch < config.max_epochs:
            if config.max_seconds is not None and time.monotonic() - started >= config.max_seconds:
                result.timed_out = True
                break
            mse, worst, loss = trainer.epoch()
            epoch += 1
            report = EpochReport(epoch, trainer.goal, mse, worst, loss)
            result.history.append(report)
            trainer.consider(mse, worst)
            if not result.reached_goal and trainer.tighten(mse):
                result.reached_goal = True
            if (start is None and config.restart_epochs and trainer.goal >= config.first_goal
                    and epoch - started_epoch >= config.restart_epochs):
                trainer = GeneratorTrainer(names, targets, body, filt, config, rng)
                started_epoch, restarts = epoch, restarts + 1
            if trainer.finishing and config.check_every and epoch % config.check_every == 0:
                evaluation = _check(trainer.checkpoint_net, filt, names, cycles, fps, lo, hi, config)
                report.check_score = evaluation.score()
                trainer.note_switches(evaluation)
                if report.check_score < checked[0]:
                    checked = (report.check_score, snapshot(trainer.checkpoint_net.state_dict()), epoch)
                foundation_met = evaluation.foundation_ratio() < 1.0
                if trainer.blends is not None and blend_stage_epoch is None:
                    trainer.start_blending()  # with the first full evaluation
                    blend_stage_epoch = epoch
            if on_epoch is not None:
                on_epoch(report)
            if checked[0] < 1.0 or (foundation_met and trainer.blends is None):
                break  # every check passes, or, with no blend stage, every gait and switch check
            if blend_stage_epoch is not None:
                blend_left -= 1
                if blend_left <= 0:
                    break
            elif result.reached_goal:
                if polish_left <= 0:
                    break
                polish_left -= 1
    except KeyboardInterrupt:
        result.interrupted = True
    result.targets_met = checked[0] < 1.0
    trainer.net.load_state_dict(checked[1] if checked[1] is not None else trainer.best_state)
    generator_seconds = time.monotonic() - started
    metadata = {
        "config": asdict(config),
        "epochs": epoch,
        "final_goal_reached": result.reached_goal,
        "interrupted": result.interrupted,
        "timed_out": result.timed_out,
        "best_worst_mse": trainer.best_score,
        "best_check_score": checked[0] if checked[1] is not None else None,
        "best_check_epoch": checked[2],
        "blend_stage_epoch": blend_stage_epoch,
        "rollbacks": trainer.rollbacks,
        "restarts": restarts,
        "switch_weights": {f"{t}<-{p}": w for (t, p), w in trainer.switch_weights.items()},
        "seconds": round(generator_seconds, 1),
        "torch_version": torch.__version__,
        "gaitset_sha256": gaitset_digest(names, cycles),
        "filter_noise": config.filter_noise,
        "started_from_gaits": None if start is None else list(start.gait_names),
        **dict(extra_metadata or {}),
    }
    result.model = model_from_modules(trainer.net, filt, names, fps, lo, hi, metadata)
    return result


def loss_curve_path(model_path: str | os.PathLike) -> Path:
    """Where the loss-curve PNG of a model goes: beside it, `<stem>.loss.png`."""
    path = Path(model_path)
    return path.with_name(f"{path.stem}.loss.png")
