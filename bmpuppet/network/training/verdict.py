"""What a training that ended without passing says: which checks failed, the gaits and switches
behind each, and what to try, so that a failed training is never silent."""

from __future__ import annotations

import os
from collections.abc import Mapping

from bmpuppet.motion.gaitset import GaitSet, load_gaitset, summarize
from bmpuppet.network.blend_evaluation import RECURRENCE_FRAMES, REPEAT_TOLERANCE, stride_between
from bmpuppet.network.evaluation import (BONE_TOLERANCE, FILTER_DISTORTION_GOAL, FIT_GOAL, SETTLE_LIMIT,
                                         STABILITY_GOAL, Evaluation, evaluate)
from bmpuppet.network.filter_evaluation import WORST_RATIO
from bmpuppet.network.measures import REACH_FLOOR_M, REACH_TOLERANCE
from bmpuppet.network.model import Model

PLANAR_SPREAD = 0.05     # a thigh or shank that changes length more than this in 2D left the plane

MORE_SEEDS = "more seeds (--jobs N, or another --seed) or a longer training (--max-epochs)"
TRY = {
    "fit": MORE_SEEDS,
    "period": MORE_SEEDS,
    "stability": MORE_SEEDS,
    "switches_settle": f"a higher --settle-weight (extra cost of a failing switch's late frames), or {MORE_SEEDS}",
    "filter_smooths_switch": f"a higher --filter-noise, or {MORE_SEEDS}",
    "filter_keeps_gaits": "a larger --filter-hidden or a lower --filter-noise",
    "gaits_keep_reach": f"a lower --filter-noise where only the filtered outputs fall short, or {MORE_SEEDS}",
    "bones_keep_length": f"a higher --filter-bone-weight, or {MORE_SEEDS}",
    "no_teleport": MORE_SEEDS,
    "filter_every_phase_median": f"a higher --filter-noise, or {MORE_SEEDS}",
    "filter_every_phase_worst": f"a higher --filter-noise, or {MORE_SEEDS}",
}
NO_BLEND_STAGE = f"--blend-runs 4 (the default blend stage; 0 trains no blends), or {MORE_SEEDS}"


def _gaits_over(evaluation: Evaluation, value, limit: float) -> list[str]:
    return [f"{g.name} {value(g):.5f}" for g in evaluation.gaits if value(g) > limit]


def _unsettled(evaluation: Evaluation) -> list[str]:
    parts = []
    for s in evaluation.switches:
        never = sum(f is None for f in s.settle_frames)
        if never:
            parts.append(f"{s.source} -> {s.target} never settles from {never} of {len(s.settle_frames)} phases")
        elif s.worst is not None and s.worst > SETTLE_LIMIT:
            parts.append(f"{s.source} -> {s.target} takes up to {s.worst} frames")
    return parts


def _short_reach(evaluation: Evaluation) -> list[str]:
    return [f"{g.name} {output} {where} at {ratio:.2f} of the data's range"
            for g in evaluation.gaits
            for output, gap, ratio, where in zip(("raw", "once filtered", "twice filtered"), g.reach_gap,
                                                 g.reach_ratio, g.reach_where) if gap > 1.0]


def failures(evaluation: Evaluation) -> dict[str, list[str]]:
    """Per failed check, the gaits, switches or blends behind it with their numbers."""
    phases, blends = evaluation.phases.switches, evaluation.blends
    limits = {
        "fit": _gaits_over(evaluation, lambda g: g.fit_mse, FIT_GOAL),
        "period": [f"{g.name} repeats every {g.period} frames, its cycle is {g.cycle_frames}"
                   for g in evaluation.gaits if g.period != g.cycle_frames],
        "stability": _gaits_over(evaluation, lambda g: g.stability_mse, STABILITY_GOAL),
        "switches_settle": _unsettled(evaluation),
        "filter_smooths_switch": [f"{s.source} -> {s.target} peak {s.twice_peak:.4f} twice filtered, "
                                  f"{s.raw_peak:.4f} raw" for s in evaluation.smoothness
                                  if s.twice_peak >= s.raw_peak],
        "filter_keeps_gaits": _gaits_over(evaluation, lambda g: max(g.filter_mse_once, g.filter_mse_twice),
                                          FILTER_DISTORTION_GOAL),
        "gaits_keep_reach": _short_reach(evaluation),
        "bones_keep_length": [f"{s.source} -> {s.target} legs off by {s.bone_error:.1%}"
                              for s in evaluation.switches if s.bone_error > BONE_TOLERANCE],
        "no_teleport": [f"{s.source} -> {s.target} moves {s.largest_move:.3f} m in a frame "
                        f"(limit {s.move_limit:.3f})" for s in evaluation.switches
                        if s.largest_move > s.move_limit],
        "filter_every_phase_median": [f"{s.source} -> {s.target} median {s.median:.3f} "
                                      f"(at most {min(1.0, s.steady_ratio):.3f})"
                                      for s in phases if not (s.median < 1.0 and s.median <= s.steady_ratio)],
        "filter_every_phase_worst": [f"{s.source} -> {s.target} worst phase {s.worst:.3f} (limit {WORST_RATIO})"
                                     for s in phases if s.worst > WORST_RATIO],
        "blends_settle": [f"{b.label} comes to a standstill" if b.standstill
                          else f"{b.label} comes back only within MSE {b.recurrence_error:.1e} of its last "
                          f"{RECURRENCE_FRAMES} frames (limit {REPEAT_TOLERANCE:g})"
                          for b in blends.blends if not b.settled],
        "blend_bones_keep_length": [f"{b.label} legs off by {b.bone_error:.1%}"
                                    for b in blends.blends if b.bone_error > BONE_TOLERANCE],
        "blend_no_teleport": [f"{b.label} moves {b.largest_move:.3f} m in a frame (limit {b.move_limit:.3f})"
                              for b in blends.blends if b.largest_move > b.move_limit],
        "blend_period_between": [f"{b.label} takes a stride every {b.stride_frames:.2f} frames, not between "
                                 f"{low + 1} and {high - 1}" for b, low, high in blends.between()
                                 if not stride_between(b.stride_frames, low, high)],
    }
    return {name: limits.get(name, []) for name, ok in evaluation.checks().items() if not ok}


def _goal_names(check: str) -> str:
    goals = {"fit": f"MSE goal {FIT_GOAL}", "stability": f"MSE goal {STABILITY_GOAL}",
             "switches_settle": f"within {SETTLE_LIMIT} frames",
             "filter_keeps_gaits": f"MSE goal {FILTER_DISTORTION_GOAL}",
             "gaits_keep_reach": f"within {REACH_TOLERANCE:.0%} or {100 * REACH_FLOOR_M:g} cm",
             "bones_keep_length": f"within {BONE_TOLERANCE:.0%}"}
    return f" ({goals[check]})" if check in goals else ""


def off_plane(gaitset: GaitSet) -> list[str]:
    """Gaits whose 2D thighs or shanks change length by more than PLANAR_SPREAD: not sagittal."""
    return [f"gait {row.name}: its 2D thighs or shanks change length by {max(row.thigh_spread, row.shank_spread):.0%} "
            f"over the cycle (above {PLANAR_SPREAD:.0%}): the clip leaves the sagittal plane, which a planar "
            "network cannot fit; check it with `bmpuppet data show` and consider leaving it out"
            for row in summarize(gaitset) if max(row.thigh_spread, row.shank_spread) > PLANAR_SPREAD]


def verdict_lines(evaluation: Evaluation, gaitset: GaitSet, seeds: Mapping[str, object] | None = None,
                  blend_stage: bool = False) -> list[str]:
    """The report printed when no checkpoint passed every check: one line per failed check with
    the gaits or switches behind it and what to try (after a blend stage, not a blend stage),
    then any gait that is not sagittal."""
    score = evaluation.score()
    tried = "" if not seeds else f" (seeds {', '.join(map(str, seeds['tried']))}: kept seed {seeds['winner']})"
    lines = [f"no checkpoint passed every check{tried}: the model written scores {score:.3f} (below 1 passes); "
             "bmpuppet evaluate --model shows every number"]
    for check, behind in failures(evaluation).items():
        where = f": {'; '.join(behind)}" if behind else " (bmpuppet evaluate names where)"
        if check in evaluation.blends.checks():
            advice = MORE_SEEDS if blend_stage else NO_BLEND_STAGE
        else:
            advice = TRY.get(check, MORE_SEEDS)
        lines.append(f"FAIL {check}{_goal_names(check)}{where}. Try {advice}")
    return lines + off_plane(gaitset)


def failure_report(model: Model, data_path: str | os.PathLike) -> list[str]:
    """Evaluate a model that passed no check in training on its gait-set file and say why."""
    gaitset = load_gaitset(data_path)
    blend_stage = bool(model.metadata.get("config", {}).get("blend_runs"))
    return verdict_lines(evaluate(model, gaitset.cycles, timed=False), gaitset, model.metadata.get("seeds"),
                         blend_stage)
