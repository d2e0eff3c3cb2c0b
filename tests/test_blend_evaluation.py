"""The blend measures of `bmpuppet evaluate` say what they claim: on made clips, and against an
oscillator stepped by hand under the same mixture of labels."""

import numpy as np
import pytest
from test_oscillator import random_model

from bmpuppet.markers import INDEX
from bmpuppet.network.blend_evaluation import (BLEND_WARMUP, BLEND_WINDOW, RECURRENCE_FRAMES, REPEAT_TOLERANCE,
                                               BlendEvaluation, BlendReport, PureGait, evaluate_blends, stride,
                                               stride_frames)
from bmpuppet.network.measures import JUMP_FACTOR, bone_lengths, oscillation_period, recurrence_error
from bmpuppet.network.oscillator import Oscillator


def test_stride_is_the_larger_fore_aft_range_of_an_ankle_about_the_pelvis():
    t = np.arange(24) * 2 * np.pi / 24
    markers = np.zeros((24, 15, 2))
    markers[:, INDEX["pelvis"], 0] = 0.3 * np.sin(t)           # the whole body sways: it cancels
    markers[:, INDEX["r_ankle"], 0] = 0.3 * np.sin(t) + 0.4 * np.sin(t)
    markers[:, INDEX["l_ankle"], 0] = 0.3 * np.sin(t) - 0.25 * np.sin(t)
    assert stride(markers) == pytest.approx(0.8)


def swinging(frames, stride_frames_):
    """Markers (frames, 15, 2) whose right ankle swings fore and aft once every `stride_frames_`."""
    markers = np.zeros((frames, 15, 2))
    markers[:, INDEX["pelvis"], 0] = 0.01 * np.arange(frames)          # walking forward: it cancels
    markers[:, INDEX["r_ankle"], 0] = markers[:, INDEX["pelvis"], 0] + 0.4 * np.sin(
        2 * np.pi * np.arange(frames) / stride_frames_ + 0.3)
    return markers


def test_frames_a_stride_are_timed_by_the_ankles_forward_swings_to_a_fraction_of_a_frame():
    assert stride_frames(swinging(360, 29.67), 89) == pytest.approx(29.67, abs=0.01)   # 89 frames, three strides
    assert stride_frames(swinging(360, 24.0), 24) == pytest.approx(24.0, abs=1e-3)
    assert stride_frames(swinging(30, 24.0), 24) == 24.0        # one forward swing: nothing to time


def gait_like(times, period):
    """(N, 30) a smooth cycle with sharp harmonics, sampled at `times` (frames) with `period` frames a stride."""
    phase = 2 * np.pi * np.asarray(times, dtype=float)[:, None] / period
    k = np.arange(1, 8)[None, :, None]
    amplitude = np.random.default_rng(3).normal(0, 0.3, (1, 7, 30)) / k
    offset = np.random.default_rng(4).uniform(0, 2 * np.pi, (1, 7, 30))
    return (amplitude * np.sin(k * phase[:, :, None] + offset)).sum(axis=1)


def test_a_stride_of_a_fractional_number_of_frames_repeats_at_no_lag_yet_comes_back_to_its_curve():
    run = gait_like(np.arange(1080), 19.7)   # ten strides in 197 frames: every posture recurs
    period, repeat_error = oscillation_period(run[720:], 90)
    assert period == 59 and repeat_error > 3 * REPEAT_TOLERANCE   # three strides are 59.1 frames
    assert recurrence_error(run[720:], run[:720], gap=10) == pytest.approx(0.0, abs=1e-12)


def test_two_rhythms_that_do_not_lock_neither_repeat_nor_come_back():
    t = np.arange(1080)
    run = 0.7 * gait_like(t, 19.7) + 0.3 * gait_like(t * 0.618, 30.0)[:, ::-1]
    assert oscillation_period(run[720:], 90)[1] > REPEAT_TOLERANCE
    assert recurrence_error(run[720:], run[:720], gap=10) > REPEAT_TOLERANCE


def test_recurrence_looks_back_only_as_far_as_it_is_given_and_no_nearer_than_the_gap():
    cycle = gait_like(np.arange(20), 20.0)
    run = np.concatenate([cycle, np.full((700, 30), 2.0), cycle])  # the cycle again, 720 frames later
    assert recurrence_error(run[-20:], run[:-20], gap=10) == pytest.approx(0.0, abs=1e-12)
    assert recurrence_error(run[-20:], run[-720:-20], gap=10) > 1.0
    still = np.linspace(0, 1e-3, 200)[:, None].repeat(30, axis=1)  # barely moving: every neighbour is near
    assert recurrence_error(still[100:], still[:100], gap=1) < 1e-10
    assert recurrence_error(still[100:], still[:100], gap=50) == pytest.approx((50 * 1e-3 / 199) ** 2)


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
    stepped = np.array([osc.step_units() for _ in range(BLEND_WARMUP + BLEND_WINDOW)])
    units, before = stepped[-BLEND_WINDOW:], stepped[-BLEND_WINDOW - RECURRENCE_FRAMES:-BLEND_WINDOW]
    period, repeat_error = oscillation_period(units[:, 0], 3 * 7)
    markers = model.to_metres(units[:, 2])
    reference = 0.5 * bone_lengths(cycles["walk_a"]).mean(axis=0) + 0.5 * bone_lengths(cycles["run"]).mean(axis=0)
    steps = {n: np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=-1).max() for n, c in cycles.items()}
    assert (blend.period, blend.repeat_error) == (period, pytest.approx(repeat_error, rel=1e-9, abs=1e-15))
    recurrence = recurrence_error(units[:, 0], before[:, 0], gap=3)   # half the 5-frame run, rounded up
    assert blend.recurrence_error == pytest.approx(recurrence, rel=1e-6, abs=1e-12)
    assert blend.bone_error == pytest.approx(np.abs(bone_lengths(markers) / reference - 1).max(), rel=1e-9)
    assert blend.largest_move == pytest.approx(np.linalg.norm(np.diff(markers, axis=0), axis=-1).max(), rel=1e-9)
    assert blend.move_limit == pytest.approx(JUMP_FACTOR * max(steps["walk_a"], steps["run"]))
    assert blend.stride == pytest.approx(stride(markers[-period:]))
    assert [g.name for g in evaluation.pure] == list(model.gait_names)
    assert blend.stride_frames == pytest.approx(stride_frames(markers, period), rel=1e-9)
    title, weights, strides, frames, settled = evaluation.series()[1]
    assert title == "walk_a to run" and weights == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert frames[2] == blend.stride_frames and strides[0] == evaluation.pure[0].stride and len(settled) == 5


def report(weight, period, **measures):
    """A blend of walk (30 frames) and run (19) that passes every check unless `measures` say otherwise."""
    values = dict(repeat_error=5 * REPEAT_TOLERANCE, recurrence_error=0.0, stride_frames=float(period),
                  bone_error=0.02, largest_move=0.1, move_limit=0.3, stride=0.8)   # repeats at no whole lag
    return BlendReport("walk", "run", weight, period, **{**values, **measures})


def made_evaluation(period=24, **measures):
    pure = [PureGait("walk", 30, 30, 30.0, 0.7, 0.7), PureGait("run", 19, 19, 19.0, 1.0, 1.0)]
    blends = [report(0.25, 30), report(0.5, period, **measures), report(0.75, 19)]
    return BlendEvaluation(blends, pure)


def test_each_blend_check_fails_on_its_own_measure_and_raises_the_score():
    assert all(made_evaluation().checks().values()) and max(made_evaluation().ratios()) < 1
    for changes, check in (({"stride_frames": 29.5}, "blend_period_between"),
                           ({"stride_frames": 19.9}, "blend_period_between"),
                           ({"recurrence_error": 2 * REPEAT_TOLERANCE}, "blends_settle"),
                           ({"bone_error": 0.06}, "blend_bones_keep_length"),
                           ({"largest_move": 0.31}, "blend_no_teleport")):
        evaluation = made_evaluation(**changes)
        failed = [name for name, ok in evaluation.checks().items() if not ok]
        assert failed == [check] and max(evaluation.ratios()) > 1


def test_a_blend_that_comes_to_a_standstill_has_not_settled_into_a_cycle():
    evaluation = made_evaluation(period=1, recurrence_error=0.0)
    assert not evaluation.blends[1].settled and evaluation.checks()["blends_settle"] is False
    assert evaluation.series()[0][4] == [True, True, False, True, True]
    assert evaluation.ratios()[1] == 2.0  # the settle ratio of the standstill, not its recurrence error of 0


def test_a_blend_of_two_gaits_of_one_length_has_no_period_to_lie_between():
    blend = BlendReport("a", "b", 0.5, 30, repeat_error=0.0, stride_frames=30.0, recurrence_error=0.0,
                        bone_error=0.0, largest_move=0.1, move_limit=0.2, stride=0.7)
    evaluation = BlendEvaluation([blend],
                                 [PureGait("a", 30, 30, 30.0, 0.7, 0.7), PureGait("b", 30, 30, 30.0, 0.7, 0.7)])
    assert evaluation.between() == [] and evaluation.checks()["blend_period_between"]
