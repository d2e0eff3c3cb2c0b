"""The blend measures of `bmpuppet evaluate` say what they claim: on made clips, and against an
oscillator stepped by hand under the same mixture of labels."""

import numpy as np
import pytest
from test_oscillator import random_model

from bmpuppet.markers import INDEX
from bmpuppet.network.blend_evaluation import (BLEND_WARMUP, BLEND_WINDOW, REPEAT_TOLERANCE, BlendEvaluation,
                                               BlendReport, PureGait, evaluate_blends, stride)
from bmpuppet.network.measures import JUMP_FACTOR, bone_lengths, oscillation_period
from bmpuppet.network.oscillator import Oscillator


def test_stride_is_the_larger_fore_aft_range_of_an_ankle_about_the_pelvis():
    t = np.arange(24) * 2 * np.pi / 24
    markers = np.zeros((24, 15, 2))
    markers[:, INDEX["pelvis"], 0] = 0.3 * np.sin(t)           # the whole body sways: it cancels
    markers[:, INDEX["r_ankle"], 0] = 0.3 * np.sin(t) + 0.4 * np.sin(t)
    markers[:, INDEX["l_ankle"], 0] = 0.3 * np.sin(t) - 0.25 * np.sin(t)
    assert stride(markers) == pytest.approx(0.8)


def test_every_pair_at_every_weight_is_measured_as_the_oscillator_runs_that_blend():
    model = random_model(gain=1.0)
    rng = np.random.default_rng(2)
    cycles = {name: rng.normal(0, 0.3, (length, 15, 2)) for name, length in zip(model.gait_names, (6, 7, 5))}
    evaluation = evaluate_blends(model, cycles)
    assert [b.label for b in evaluation.blends] == [
        "walk_a:0.75+walk_b:0.25", "walk_a:0.5+walk_b:0.5", "walk_a:0.25+walk_b:0.75",
        "walk_a:0.75+run:0.25", "walk_a:0.5+run:0.5", "walk_a:0.25+run:0.75",
        "walk_b:0.75+run:0.25", "walk_b:0.5+run:0.5", "walk_b:0.25+run:0.75"]
    blend = evaluation.blends[4]
    osc = Oscillator(model)
    osc.set_blend({"walk_a": 0.5, "run": 0.5})
    units = np.array([osc.step_units() for _ in range(BLEND_WARMUP + BLEND_WINDOW)])[-BLEND_WINDOW:]
    period, repeat_error = oscillation_period(units[:, 0], 3 * 7)
    markers = model.to_metres(units[:, 2])
    reference = 0.5 * bone_lengths(cycles["walk_a"]).mean(axis=0) + 0.5 * bone_lengths(cycles["run"]).mean(axis=0)
    steps = {n: np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=-1).max() for n, c in cycles.items()}
    assert (blend.period, blend.repeat_error) == (period, pytest.approx(repeat_error, rel=1e-9, abs=1e-15))
    assert blend.bone_error == pytest.approx(np.abs(bone_lengths(markers) / reference - 1).max(), rel=1e-9)
    assert blend.largest_move == pytest.approx(np.linalg.norm(np.diff(markers, axis=0), axis=-1).max(), rel=1e-9)
    assert blend.move_limit == pytest.approx(JUMP_FACTOR * max(steps["walk_a"], steps["run"]))
    assert blend.stride == pytest.approx(stride(markers[-period:]))
    assert [g.name for g in evaluation.pure] == list(model.gait_names)
    title, weights, strides, periods, settled = evaluation.series()[1]
    assert title == "walk_a to run" and weights == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert periods[2] == blend.period and strides[0] == evaluation.pure[0].stride and len(settled) == 5


def made_evaluation(period=24, repeat_error=0.0, bone_error=0.02, largest_move=0.1):
    pure = [PureGait("walk", 30, 30, 0.7, 0.7), PureGait("run", 19, 19, 1.0, 1.0)]
    blends = [BlendReport("walk", "run", weight, 30 if weight < 0.5 else 19, 0.0, 0.02, 0.1, 0.3, 0.8)
              for weight in (0.25, 0.75)]
    blends.insert(1, BlendReport("walk", "run", 0.5, period, repeat_error, bone_error, largest_move, 0.3, 0.85))
    return BlendEvaluation(blends, pure)


def test_each_blend_check_fails_on_its_own_measure_and_raises_the_score():
    assert all(made_evaluation().checks().values()) and max(made_evaluation().ratios()) < 1
    for changes, check in (({"period": 30}, "blend_period_between"), ({"period": 19}, "blend_period_between"),
                           ({"repeat_error": 2 * REPEAT_TOLERANCE}, "blends_settle"),
                           ({"bone_error": 0.06}, "blend_bones_keep_length"),
                           ({"largest_move": 0.31}, "blend_no_teleport")):
        evaluation = made_evaluation(**changes)
        failed = [name for name, ok in evaluation.checks().items() if not ok]
        assert failed == [check] and max(evaluation.ratios()) > 1


def test_a_blend_that_comes_to_a_standstill_has_not_settled_into_a_cycle():
    evaluation = made_evaluation(period=1, repeat_error=0.0)
    assert not evaluation.blends[1].settled and evaluation.checks()["blends_settle"] is False
    assert evaluation.series()[0][4] == [True, True, False, True, True]
    assert evaluation.ratios()[1] == 2.0  # the settle ratio of the standstill, not its repeat error of 0


def test_a_blend_of_two_gaits_of_one_length_has_no_period_to_lie_between():
    evaluation = BlendEvaluation([BlendReport("a", "b", 0.5, 30, 0.0, 0.0, 0.1, 0.2, 0.7)],
                                 [PureGait("a", 30, 30, 0.7, 0.7), PureGait("b", 30, 30, 0.7, 0.7)])
    assert evaluation.between() == [] and evaluation.checks()["blend_period_between"]
