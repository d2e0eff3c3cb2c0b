"""`bmpuppet train` and `bmpuppet evaluate`: make the oscillator and measure it against the paper.

torch, tqdm and matplotlib are imported inside the handlers, so other commands start fast.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from bmpuppet.assets import DEFAULT_GAITSET, DEFAULT_MODEL

if TYPE_CHECKING:
    from bmpuppet.network.training.config import TrainConfig

DEFAULTS_NOTE = "the README gives the exact command of the shipped model"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `train` and `evaluate`."""
    from bmpuppet.network.evaluation import SETTLE_LIMIT
    from bmpuppet.network.training.config import TrainConfig
    from bmpuppet.network.training.seeds import default_jobs

    d = TrainConfig()
    train = subparsers.add_parser(
        "train", help="train generator and transition filter on a gait set",
        description="Train the Elman generator (BPTT, adaptive goal, every cycle an attractor) and the "
                    f"transition filter; writes the model and <stem>.loss.png beside it; {DEFAULTS_NOTE}. "
                    "Stops at the first checkpoint that passes every check of `bmpuppet evaluate` (exit 0), "
                    "or at its limits with the failing checks named (exit 1). Ctrl-C, SIGTERM, SIGHUP and "
                    "--max-minutes write the best checkpoint so far, print its verdict and exit 130, 143, "
                    "129 and 1.")
    train.add_argument("--data", type=Path, default=DEFAULT_GAITSET, metavar="SET.npz",
                       help="gait set (default: the shipped one)")
    train.add_argument("-o", "--output", type=Path, default=Path("model.npz"), metavar="MODEL",
                       help="model file to write (default: model.npz)")
    train.add_argument("--from", type=Path, dest="start", metavar="MODEL",
                       help="start from this model's weights: gaits the set shares with it keep their label "
                            "columns, new gaits get new ones, gaits the set lacks are dropped (its hidden sizes "
                            "must be --hidden and --filter-hidden)")
    train.add_argument("--hidden", type=int, default=d.hidden, help=f"generator hidden units (default {d.hidden})")
    train.add_argument("--filter-hidden", type=int, default=d.filter_hidden,
                       help=f"transition filter hidden units (default {d.filter_hidden})")
    train.add_argument("--goal", type=float, default=d.goal,
                       help=f"final MSE goal per gait in [-1, 1] units (default {d.goal})")
    train.add_argument("--seed", type=int, default=d.seed,
                       help=f"random seed; with --jobs N, seeds SEED to SEED+N-1 (default {d.seed})")
    train.add_argument("--jobs", type=int, default=default_jobs(), metavar="N",
                       help="seeds trained side by side, one process each; keeps the one that passes every "
                            "check at the fewest epochs (then the lower seed), else the best score; the "
                            "model depends only on --seed and --jobs (default: this machine's cores, "
                            f"{default_jobs()})")
    train.add_argument("--threads", type=int, default=d.threads,
                       help=f"CPU threads of each seed, torch and numpy's BLAS (default {d.threads})")
    train.add_argument("--max-minutes", type=float, metavar="M",
                       help="stop after M minutes of training, write the best checkpoint so far, print its "
                            "verdict and exit 1 (default: no limit; a time limit makes the result depend on "
                            "the machine's speed)")
    train.add_argument("--max-epochs", type=int, default=d.max_epochs, help=f"epoch limit (default {d.max_epochs})")
    train.add_argument("--settle-weight", type=float, default=d.settle_weight,
                       help="near the final goal, extra cost of the frames of a switch that failed the last check "
                            f"still off the target's cycle after {SETTLE_LIMIT} frames; 0 = none "
                            f"(default {d.settle_weight:g})")
    train.add_argument("--reweigh", action=argparse.BooleanOptionalAction, default=d.reweigh_switches,
                       help="near the final goal, double the weight of switches that failed the last check "
                            "(default: on)")
    train.add_argument("--filter-noise", type=float, default=d.filter_noise,
                       help=f"input noise of the denoising filter, [-1, 1] units; 0 = plain auto-associator "
                            f"(default {d.filter_noise})")
    train.add_argument("--filter-bone-weight", type=float, default=d.filter_bone_weight,
                       help="extra cost of filtered frames whose thighs and shanks change length; 0 = the "
                            f"paper's plain reconstruction error (default {d.filter_bone_weight:g})")
    train.add_argument("--blend-runs", type=int, default=d.blend_runs,
                       help="runs per pair of gaits under mixtures of their labels in the blend stage, which "
                            "starts at the first full evaluation near the final goal and lasts up to "
                            f"{d.blend_epochs} epochs; 0 = no blend stage, which trains faster and fails "
                            f"the blend checks (default {d.blend_runs}, the shipped model's)")
    train.add_argument("--force", action="store_true", help="replace the model file and its loss curve")
    train.set_defaults(handler=run_train)

    evaluate = subparsers.add_parser(
        "evaluate", help="measure fit, period, stability, every switch, smoothness and bodily checks",
        description="Measure a model on the numpy runtime against the targets of the paper; exit code 1 "
                    "when a target fails. Definitions are in bmpuppet/network/evaluation.py and the README.")
    evaluate.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="model (default: the shipped one)")
    evaluate.add_argument("--data", type=Path, default=DEFAULT_GAITSET, metavar="SET.npz",
                          help="the gait set the model was trained on (default: the shipped one)")
    evaluate.add_argument("--json", action="store_true", help="print every number as JSON")
    evaluate.add_argument("--plot", type=Path, metavar="FIG.png",
                          help="also draw the paper's Figure 2 (smoothness around a switch) to this PNG")
    evaluate.add_argument("--blend-plot", type=Path, metavar="FIG.png",
                          help="also draw stride and frames a stride against the blend weight of every pair "
                               "of gaits to this PNG")
    evaluate.add_argument("--blend-step", type=float, default=0.25, metavar="S",
                          help="measure every blend at each multiple of S between 0 and 1 (default 0.25: 0.25, "
                               "0.5 and 0.75, the weights training is checked at; 0.05 shows the weights between)")
    evaluate.add_argument("--force", action="store_true", help="replace the plot files if they exist")
    evaluate.set_defaults(handler=run_evaluate)


def train_config(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig that `train`'s options ask for: every other figure keeps its default."""
    from dataclasses import replace

    from bmpuppet.errors import InputError
    from bmpuppet.network.training.config import TrainConfig

    if args.max_minutes is not None and args.max_minutes <= 0:
        raise InputError(f"--max-minutes must be above 0, got {args.max_minutes:g}")
    return replace(TrainConfig(), hidden=args.hidden, filter_hidden=args.filter_hidden, goal=args.goal,
                   seed=args.seed, threads=args.threads,
                   max_seconds=None if args.max_minutes is None else 60.0 * args.max_minutes,
                   max_epochs=args.max_epochs, settle_weight=args.settle_weight, reweigh_switches=args.reweigh,
                   filter_noise=args.filter_noise, filter_bone_weight=args.filter_bone_weight,
                   blend_runs=args.blend_runs)


def run_train(args: argparse.Namespace) -> int:
    """Train with a progress bar of each gait's MSE and the goal; write the best checkpoint, even
    when stopped, and print one verdict: that of `bmpuppet evaluate` on the file written."""

    from bmpuppet.network.training import require_training_extra

    require_training_extra("bmpuppet train")
    from tqdm import tqdm

    from bmpuppet.network.evaluation import FOUNDATION_RANK
    from bmpuppet.cli.data import print_mixed_bodies
    from bmpuppet.network.training.files import train_file
    from bmpuppet.stops import EXIT_INTERRUPTED
    from bmpuppet.network.training.interrupt import stop_signals
    from bmpuppet.network.training.seeds import describe_seeds
    from bmpuppet.network.training.train import loss_curve_path
    from bmpuppet.network.training.verdict import failure_report

    config = train_config(args)
    bars: dict[int, tqdm] = {}

    def progress(seed: int, report) -> None:
        if seed not in bars:
            bars[seed] = tqdm(total=config.max_epochs, unit="epoch", dynamic_ncols=True, position=len(bars),
                              desc=f"seed {seed}" if args.jobs > 1 else None)
        bars[seed].update(1)
        bars[seed].set_postfix_str(" ".join(f"{n}={v:.5f}" for n, v in report.mse.items())
                                   + f" goal={report.goal:.5f}", refresh=False)

    with stop_signals() as signals:
        try:
            result = train_file(args.data, args.output, config, overwrite=args.force, jobs=args.jobs,
                                on_epoch=progress, shield=signals.shield, on_start=print_mixed_bodies,
                                start_path=args.start)
        finally:
            for bar in bars.values():
                bar.close()
        meta = result.model.metadata
        if result.interrupted:
            ended = f"stopped by {signals.name}"
        elif result.timed_out:
            ended = f"stopped at the time limit of {args.max_minutes:g} min"
        elif result.targets_met:
            ended = "every check of bmpuppet evaluate passes"
        elif not config.blend_runs and meta["best_check_score"] is not None \
                and meta["best_check_score"] < FOUNDATION_RANK:
            ended = "every gait and switch check passes; --blend-runs 0 trains no blends"
        else:
            ended = f"stopped at its limit ({meta['epochs']} of {config.max_epochs} epochs or the last stage's end)"
        print(f"{ended}: {meta['epochs']} epochs in {meta['seconds']} s")
        if meta["best_check_epoch"] is not None:
            print(f"kept the weights of epoch {meta['best_check_epoch']}, the best evaluation score "
                  f"{meta['best_check_score']:.3f} (below 1: every check passes)")
        else:
            print("no checkpoint was evaluated yet (the first comes near the final goal): kept the weights "
                  f"with the lowest worst-start MSE, {meta['best_worst_mse']:.5f}")
        if args.jobs > 1:
            print("\n".join(describe_seeds(meta["seeds"])))
        print(f"wrote {args.output}" + (f" and {loss_curve_path(args.output)}" if result.history else ""))
        failed = 1 if result.timed_out or not result.targets_met else 0
        code = signals.exit_code or (EXIT_INTERRUPTED if result.interrupted else failed)
        try:
            if result.targets_met:
                print("verdict: every check passes (bmpuppet evaluate --model shows every number)")
            else:
                print("\n".join(failure_report(result.model, args.data)))
        except KeyboardInterrupt:
            print("bmpuppet: the verdict was cut short; bmpuppet evaluate --model gives it")
        return signals.exit_code or code   # a signal during the verdict still ends with its code


def run_evaluate(args: argparse.Namespace) -> int:
    """Evaluate, print a table or JSON, optionally plot Figure 2 and the blends; exit 1 if a
    target fails."""
    from bmpuppet.errors import OverwriteError
    from bmpuppet.network.blend_evaluation import blend_weights
    from bmpuppet.network.evaluation import evaluate_file

    weights = blend_weights(args.blend_step)
    figures = [path for path in (args.plot, args.blend_plot) if path is not None]
    for path in figures:
        if path.exists() and not args.force:
            raise OverwriteError(f"{path} exists; pass --force to replace it")
    evaluation = evaluate_file(args.model, args.data, weights)
    if args.plot is not None:
        from bmpuppet.network.evaluation import SWITCH_FRAME
        from bmpuppet.render.plots import save_smoothness_figure

        panels = [(f"{s.source} -> {s.target}", s.raw, s.once, s.twice) for s in evaluation.smoothness]
        save_smoothness_figure(args.plot, panels, SWITCH_FRAME, overwrite=args.force)
    if args.blend_plot is not None:
        from bmpuppet.render.plots import save_blend_figure

        save_blend_figure(args.blend_plot, evaluation.blends.series(), overwrite=args.force)
    if args.json:
        print(json.dumps(evaluation.as_dict(), indent=1))
    else:
        print(evaluation.describe())
        for path in figures:
            print(f"wrote {path}")
    return 0 if all(evaluation.checks().values()) else 1
