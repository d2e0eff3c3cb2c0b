"""A training that passes no check says which checks failed, the gaits, switches and blends
behind them, what to try, and which gait is not sagittal."""

from dataclasses import replace

import numpy as np
from test_train import NAMES, TINY, tiny_cycles

from bmpuppet.markers import INDEX
from bmpuppet.motion.gaitset import GaitSet
from bmpuppet.network.evaluation import evaluate
from bmpuppet.network.training.train import train
from bmpuppet.network.training.verdict import failures, off_plane, verdict_lines


def legs_at_length(frames: int, stretch: float) -> np.ndarray:
    """A cycle whose thighs and shanks swing at constant length, the right thigh also stretching
    by `stretch` of its length over the cycle (what a clip leaving the plane shows in 2D)."""
    t = np.arange(frames) * 2 * np.pi / frames
    cycle = np.zeros((frames, 15, 2))
    for side, phase in (("r", 0.0), ("l", np.pi)):
        hip, knee, ankle = (INDEX[f"{side}_{joint}"] for joint in ("hip", "knee", "ankle"))
        cycle[:, hip] = (0.0, 1.0)
        thigh = 0.45 * (1 + (stretch * (0.5 + 0.5 * np.sin(t)) if side == "r" else 0))
        swing = 0.4 * np.sin(t + phase)
        cycle[:, knee, 0] = thigh * np.sin(swing)
        cycle[:, knee, 1] = 1.0 - thigh * np.cos(swing)
        cycle[:, ankle, 0] = cycle[:, knee, 0] + 0.42 * np.sin(swing - 0.3)
        cycle[:, ankle, 1] = cycle[:, knee, 1] - 0.42 * np.cos(swing - 0.3)
    return cycle


def test_a_gait_whose_legs_change_length_in_2d_is_named_as_leaving_the_plane():
    gaitset = GaitSet(("walk", "crawl"), 24.0, {"walk": legs_at_length(30, 0.0), "crawl": legs_at_length(40, 0.3)})
    lines = off_plane(gaitset)
    assert len(lines) == 1 and lines[0].startswith("gait crawl:") and "leaves the sagittal plane" in lines[0]


def test_every_failed_check_names_its_gaits_and_what_to_try():
    cycles = tiny_cycles()
    model = train(NAMES, cycles, 24.0, replace(TINY, max_epochs=5, filter_epochs=5)).model
    evaluation = evaluate(model, cycles, stability_frames=500, timed=False)
    failed = failures(evaluation)
    assert set(failed) == {name for name, ok in evaluation.checks().items() if not ok}
    assert {"fit", "stability"} <= set(failed)
    assert all(failed.values()), {check: behind for check, behind in failed.items() if not behind}
    assert any(check.startswith("blend") for check in failed)  # blends are named too, not only gaits
    assert all(part.split()[0] in NAMES for part in failed["fit"])
    lines = verdict_lines(evaluation, GaitSet(NAMES, 24.0, cycles), {"tried": [0, 1], "winner": 1})
    assert lines[0].startswith("no checkpoint passed every check (seeds 0, 1: kept seed 1)")
    assert f"{evaluation.score():.3f}" in lines[0]
    fit_line = next(line for line in lines if line.startswith("FAIL fit"))
    assert "slow" in fit_line and "fast" in fit_line and "Try more seeds" in fit_line
    blend_line = next(line for line in lines if line.startswith("FAIL blend"))
    assert "Try --blend-runs 4" in blend_line
    after_stage = verdict_lines(evaluation, GaitSet(NAMES, 24.0, cycles), blend_stage=True)
    assert "Try more seeds" in next(line for line in after_stage if line.startswith("FAIL blend"))


def test_a_gait_short_of_its_reach_is_named_with_the_output_and_the_range_and_what_to_try():
    from test_metrics import passing_evaluation

    evaluation = passing_evaluation()
    evaluation.gaits[0].reach_gap[2], evaluation.gaits[0].reach_ratio[2] = 1.5, 0.93
    assert failures(evaluation) == {"gaits_keep_reach": ["a twice filtered r_ankle x at 0.93 of the data's range"]}
    lines = verdict_lines(evaluation, GaitSet(("a",), 24.0, {"a": legs_at_length(30, 0.0)}))
    assert lines[1] == ("FAIL gaits_keep_reach (within 3% or 1 cm): a twice filtered r_ankle x at 0.93 of the data's "
                        "range. Try a lower --filter-noise where only the filtered outputs fall short, or more seeds "
                        "(--jobs N, or another --seed) or a longer training (--max-epochs)")
