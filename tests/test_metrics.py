"""The measures behind `bmpuppet evaluate` say what they claim on signals whose answer is known."""

import json

import numpy as np
import pytest
from test_oscillator import random_model

from bmpuppet.markers import BONES, INDEX
from bmpuppet.network.evaluation import (FIT_CYCLES, FOUNDATION_RANK, GRACE, JUMP_FACTOR, SETTLE_RUN, SETTLE_TOLERANCE,
                                         best_phase, evaluate, evaluate_checkpoint, oscillation_period,
                                         settle_frames)
from bmpuppet.network.measures import LEG_BONES
from bmpuppet.network.oscillator import Oscillator

RNG = np.random.default_rng(4)


def looped(cycle, start, frames):
    return cycle[(start + np.arange(frames)) % len(cycle)]


def test_best_phase_finds_where_the_frames_join_the_cycle():
    cycle = RNG.uniform(-1, 1, (9, 30))
    mse, phase = best_phase(looped(cycle, 4, 20), cycle)
    assert phase == 4 and mse == pytest.approx(0.0)


def test_period_is_the_smallest_repeating_lag_not_a_multiple():
    cycle = RNG.uniform(-1, 1, (7, 30))
    assert oscillation_period(looped(cycle, 0, 100), 21)[0] == 7
    assert oscillation_period(np.ones((50, 30)), 10)[0] == 1


def test_settle_counts_frames_until_every_later_frame_is_on_the_cycle():
    cycle = RNG.uniform(-1, 1, (5, 30))
    run = looped(cycle, 2, 80)
    run[:10] += 1.0
    assert settle_frames(run, cycle) == 10
    run[30] += 2 * SETTLE_TOLERANCE ** 0.5
    assert settle_frames(run, cycle) == 31
    run[29] += 0.5 * SETTLE_TOLERANCE ** 0.5
    assert settle_frames(run, cycle) == 31
    assert settle_frames(looped(cycle, 0, 80), cycle) == 0


def test_a_run_that_never_reaches_the_cycle_does_not_settle():
    cycle = RNG.uniform(-1, 1, (5, 30))
    other = RNG.uniform(-1, 1, (6, 30))
    assert settle_frames(looped(other, 0, 80), cycle) is None


def test_evaluation_covers_every_ordered_switch_from_every_frame_and_is_plain_json():
    model = random_model(gain=1.0)
    rng = np.random.default_rng(2)
    cycles = {name: rng.normal(0, 0.3, (length, 15, 2)) for name, length in zip(model.gait_names, (6, 7, 5))}
    evaluation = evaluate(model, cycles, stability_frames=300)
    assert [(s.source, s.target) for s in evaluation.switches] == [
        ("walk_a", "walk_b"), ("walk_a", "run"), ("walk_b", "walk_a"), ("walk_b", "run"),
        ("run", "walk_a"), ("run", "walk_b")]
    assert [len(s.settle_frames) for s in evaluation.switches] == [6, 6, 7, 7, 5, 5]
    steps = {n: np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=-1).max() for n, c in cycles.items()}
    assert evaluation.switches[0].move_limit == pytest.approx(JUMP_FACTOR * steps["walk_b"])
    assert not evaluation.checks()["fit"]
    assert len(evaluation.smoothness[0].raw) == 95
    assert all(len(g.reach_gap) == len(g.reach_ratio) == len(g.reach_where) == 3 for g in evaluation.gaits)
    assert evaluation.checks()["gaits_keep_reach"] == all(max(g.reach_gap) <= 1.0 for g in evaluation.gaits)
    json.dumps(evaluation.as_dict(), allow_nan=False)


def limbs_swinging(ankle_range: float, wrist_range: float, frames: int = 24) -> np.ndarray:
    """Markers at rest but the right ankle swinging fore-aft and the left wrist up and down,
    each over the range given (metres), sinusoidally (frames a multiple of 4 reach both peaks)."""
    markers = np.zeros((frames, 15, 2))
    phase = np.sin(2 * np.pi * np.arange(frames) / frames)
    markers[:, INDEX["r_ankle"], 0] = 0.5 * ankle_range * phase
    markers[:, INDEX["l_wrist"], 1] = 1.0 + 0.5 * wrist_range * phase
    return markers


@pytest.mark.parametrize("ankle, wrist, expected", [
    (0.36, 0.194, (0.04 / 0.012, 0.9, "r_ankle x")),     # 10% short at 3% of 0.4 m; the wrist within 1 cm
    (0.392, 0.185, (0.015 / 0.01, 0.925, "l_wrist y")),  # the ankle within 3%; the wrist 1.5 cm short of 0.2 m
    (0.41, 0.2, (0.01 / 0.012, 1.025, "r_ankle x")),     # a longer swing, within 3%: below 1
])
def test_reach_is_the_range_furthest_from_the_datas_over_what_it_may_be(ankle, wrist, expected):
    from bmpuppet.network.measures import reach

    gap, ratio, where = reach(limbs_swinging(ankle, wrist), limbs_swinging(0.4, 0.2, frames=32))
    assert (gap, ratio, where) == (pytest.approx(expected[0]), pytest.approx(expected[1]), expected[2])


def test_a_checkpoint_evaluation_scores_as_the_full_one_and_skips_blends_only_while_a_foundation_check_fails(
        monkeypatch):
    from bmpuppet.network.evaluation import Evaluation

    model = random_model(gain=1.0)
    rng = np.random.default_rng(2)
    cycles = {name: rng.normal(0, 0.3, (length, 15, 2)) for name, length in zip(model.gait_names, (6, 7, 5))}
    full = evaluate(model, cycles, stability_frames=300, timed=False)
    checkpoint = evaluate_checkpoint(model, cycles, 300)
    assert full.foundation_ratio() >= 1.0 and full.blends.blends and not checkpoint.blends.blends
    assert (checkpoint.score(), checkpoint.foundation_ratio()) == (full.score(), full.foundation_ratio())
    assert checkpoint.switches == full.switches and checkpoint.gaits == full.gaits
    monkeypatch.setattr(Evaluation, "foundation_ratio", lambda self: 0.5)
    passing = evaluate_checkpoint(model, cycles, 300)
    assert passing.blends == full.blends and passing.phases == full.phases and passing.blends.blends


def test_a_switchs_body_measures_are_those_of_the_oscillator_switched_at_each_frame_of_the_cycle():
    model = random_model(gain=1.0)
    rng = np.random.default_rng(2)
    cycles = {name: rng.normal(0, 0.3, (length, 15, 2)) for name, length in zip(model.gait_names, (6, 7, 5))}
    switch = evaluate(model, cycles, stability_frames=300).switches[1]
    assert (switch.source, switch.target) == ("walk_a", "run")
    reference = [np.linalg.norm(cycles["run"][:, INDEX[a]] - cycles["run"][:, INDEX[b]], axis=-1).mean()
                 for a, b in (BONES[name] for name in LEG_BONES)]
    bone_error, largest_move = 0.0, 0.0
    for frame in range(6):
        osc = Oscillator(model)
        osc.set_gait("walk_a")
        for _ in range(GRACE + FIT_CYCLES * 6 + frame + 1):
            shown = osc.step_all()[2]
        osc.set_gait("run")
        markers = np.array([shown] + [osc.step_all()[2] for _ in range(SETTLE_RUN)])
        for (a, b), length in zip((BONES[name] for name in LEG_BONES), reference):
            stretch = np.linalg.norm(markers[:, INDEX[a]] - markers[:, INDEX[b]], axis=-1) / length - 1.0
            bone_error = max(bone_error, np.abs(stretch).max())
        largest_move = max(largest_move, np.linalg.norm(np.diff(markers, axis=0), axis=-1).max())
    assert switch.bone_error == pytest.approx(bone_error, rel=1e-9)
    assert switch.largest_move == pytest.approx(largest_move, rel=1e-9)


def passing_evaluation():
    from bmpuppet.network.evaluation import Evaluation, GaitReport, SmoothnessReport, SwitchReport

    gaits = [GaitReport("a", 10, 0.0005, 10, 0.0, 0.001, 0.0005, 0.001, reach_gap=[0.2, 0.5, 0.7],
                        reach_ratio=[1.0, 0.99, 0.98], reach_where=["r_ankle x"] * 3)]
    switches = [SwitchReport("a", "b", [3, 40], 40, 21.5, 0.04, 0.1, 0.15)]
    smoothness = [SmoothnessReport("a", "b", [0.1], [0.08], [0.05], 0.1, 0.05)]
    return Evaluation(gaits, switches, smoothness, step_median_us=30.0)


def test_score_is_below_one_exactly_when_every_check_passes():
    evaluation = passing_evaluation()
    assert all(evaluation.checks().values()) and evaluation.score() < 1
    evaluation.switches[0].settle_frames = [3, None]
    evaluation.switches[0].worst = None
    assert not evaluation.checks()["switches_settle"] and evaluation.score() == pytest.approx(FOUNDATION_RANK + 2.5)
    evaluation = passing_evaluation()
    evaluation.smoothness[0].twice_peak = 0.11
    assert not evaluation.checks()["filter_smooths_switch"] and evaluation.score() > 1
    evaluation = passing_evaluation()
    evaluation.gaits[0].reach_gap[2] = 1.2                          # twice filtered, short of the data's range
    assert not evaluation.checks()["gaits_keep_reach"] and evaluation.score() == pytest.approx(FOUNDATION_RANK + 1.2)


def test_a_failing_blend_ranks_above_any_failing_gait_or_switch_check():
    from bmpuppet.network.blend_evaluation import BlendEvaluation, BlendReport, PureGait

    evaluation = passing_evaluation()
    evaluation.blends = BlendEvaluation([BlendReport("a", "b", 0.5, 10, repeat_error=0.5, stride_frames=10.0,
                                                     recurrence_error=0.5, bone_error=0.3, largest_move=0.1,
                                                     move_limit=0.15, stride=0.7)],
                                        [PureGait("a", 10, 10, 10.0, 0.7, 0.7), PureGait("b", 12, 12, 12.0, 0.8, 0.8)])
    assert not evaluation.checks()["blends_settle"] and 1 < evaluation.score() <= FOUNDATION_RANK
    evaluation.gaits[0].fit_mse = 0.00101
    assert evaluation.score() > FOUNDATION_RANK + 1
