"""Training is reproducible, learns a tiny set in seconds, and keeps the best model on Ctrl-C."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from bmpuppet.errors import OverwriteError
from bmpuppet.motion.gaitset import GaitSet, save_gaitset
from bmpuppet.markers import BONES, INDEX
from bmpuppet.network.evaluation import best_phase, run_units
from bmpuppet.network.measures import LEG_BONES
from bmpuppet.network.model import load_model
from bmpuppet.network.oscillator import Oscillator
from bmpuppet.network.model import gaitset_digest
from bmpuppet.network.training.files import train_file
from bmpuppet.network.training.train import TrainConfig, loss_curve_path, train

torch.set_num_threads(1)
NAMES = ("slow", "fast")


def tiny_cycles():
    """Two smooth looping cycles of 15 markers, 8 and 6 frames long (metres)."""
    rng = np.random.default_rng(5)
    base, amplitude, phase = rng.normal(0, 0.3, (15, 2)), rng.uniform(0.02, 0.1, (15, 2)), rng.uniform(0, 6, (15, 2))
    cycles = {}
    for name, length, scale in (("slow", 8, 1.0), ("fast", 6, 1.6)):
        t = np.arange(length)[:, None, None] * 2 * np.pi / length
        cycles[name] = base + scale * amplitude * np.sin(t + phase)
    return cycles


# The tiny cycles are not rigid bodies, so the body-limit, smoothness and filter bone penalties are
# off for them, and so are the blend runs (which pay only for what a body forbids).
TINY = TrainConfig(hidden=32, filter_hidden=8, first_goal=0.05, goal=0.01, attractor_goal=0.05, grace=8,
                   scored_frames=16, phase_samples=4, noise_starts=2, learning_rate=5e-3,
                   attractor_learning_rate=5e-3, final_learning_rate=2e-3, max_epochs=600,
                   move_weight=0.0, bone_weight=0.0, smooth_weight=0.0, polish_epochs=0, check_every=0,
                   filter_epochs=300, filter_bone_weight=0.0, blend_runs=0, threads=1)


def filter_pass(model, frames):
    """One pass of a model's transition filter over frames (N, 30) in [-1, 1] units."""
    hidden = np.tanh(frames @ model.f_w_in.T + model.f_b_in)
    return np.tanh(hidden @ model.f_w_out.T + model.f_b_out)


def tiny_trainer(config):
    """A generator trainer on the tiny cycles and its targets in [-1, 1] units."""
    from bmpuppet.network.model import coordinate_range
    from bmpuppet.network.nets import TransitionFilter
    from bmpuppet.network.training.body import BodyLimits
    from bmpuppet.network.training.generator import GeneratorTrainer

    cycles = tiny_cycles()
    lo, hi = coordinate_range(cycles[n] for n in NAMES)
    targets = [2.0 * (cycles[n].reshape(len(cycles[n]), -1) - lo) / (hi - lo) - 1.0 for n in NAMES]
    trainer = GeneratorTrainer(NAMES, targets, BodyLimits(list(cycles.values()), lo, hi, config),
                               TransitionFilter(config.filter_hidden), config, torch.Generator().manual_seed(0))
    return trainer, targets


def test_same_seed_same_model_and_other_seed_another():
    config = replace(TINY, max_epochs=15, filter_epochs=20)
    first = train(NAMES, tiny_cycles(), 24.0, config).model
    again = train(NAMES, tiny_cycles(), 24.0, config).model
    other = train(NAMES, tiny_cycles(), 24.0, replace(config, seed=1)).model
    for name in ("w_context", "w_out", "f_w_in"):
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    assert not np.array_equal(first.w_context, other.w_context)


def test_a_generator_stuck_before_the_first_goal_is_drawn_afresh_from_its_own_seed():
    stuck = replace(TINY, first_goal=1e-6, goal=5e-7, max_epochs=12, restart_epochs=5, filter_epochs=20)
    restarted = train(NAMES, tiny_cycles(), 24.0, stuck).model
    again = train(NAMES, tiny_cycles(), 24.0, stuck).model
    kept = train(NAMES, tiny_cycles(), 24.0, replace(stuck, restart_epochs=0)).model
    assert (restarted.metadata["restarts"], kept.metadata["restarts"]) == (2, 0)
    np.testing.assert_array_equal(restarted.w_context, again.w_context)
    assert not np.array_equal(restarted.w_context, kept.w_context)


def test_a_failing_switch_still_off_its_cycle_after_the_settle_limit_pays_for_those_frames_only():
    from bmpuppet.network.evaluation import SETTLE_LIMIT

    config = replace(TINY, grace=24, scored_frames=60, settle_weight=4.0, settle_margin=0.001)
    trainer, targets = tiny_trainer(config)
    trainer.steady_cycles = [torch.as_tensor(t, dtype=torch.float32) for t in targets]
    cycle = torch.as_tensor(targets[0], dtype=torch.float32)
    on_cycle = cycle[torch.arange(config.scored_frames) % len(cycle)][None]
    late_off, early_off = on_cycle.clone(), on_cycle.clone()
    settle_from = SETTLE_LIMIT - config.grace
    late_off[:, settle_from:] += 0.1              # per-frame MSE 0.01 from the settle limit on
    early_off[:, :settle_from] += 0.1             # the same, but only before it
    cost = {name: float(trainer._own_cycle_cost(0, unsettled, run))
            for name, unsettled, run in (("on", True, on_cycle), ("late", True, late_off),
                                         ("late, settled last check", False, late_off), ("early", True, early_off))}
    assert cost["on"] == pytest.approx(0.0, abs=1e-6)  # float32: |y|^2 - 2 y.t + |t|^2
    late_share = 1 - settle_from / config.scored_frames
    assert cost["late, settled last check"] == pytest.approx(0.01 * late_share, rel=1e-3)
    assert cost["late"] == pytest.approx(0.01 * late_share + 4.0 * (0.01 - 0.001), rel=1e-3)
    assert cost["early"] == pytest.approx(0.01 * (1 - late_share), rel=1e-3)


def test_checkpoints_are_the_moving_average_of_the_weights_and_a_rollback_starts_it_again():
    trainer, _ = tiny_trainer(replace(TINY, average_decay=0.75))
    steps = []
    for _ in range(3):
        trainer.epoch()
        steps.append(trainer.net.w_context.detach().clone())
    # the average starts at the first step's weights, then moves a quarter of the way each step
    expected = 0.75 * (0.75 * steps[0] + 0.25 * steps[1]) + 0.25 * steps[2]
    torch.testing.assert_close(trainer.checkpoint_net.w_context, expected, rtol=0, atol=1e-6)
    assert not torch.allclose(trainer.checkpoint_net.w_context, steps[2], atol=1e-6)
    trainer.best_score = 1e-9                     # the next epoch's error is a collapse from it: roll back
    trainer.goal = TINY.attractor_goal
    trainer.consider({"slow": 1.0, "fast": 1.0}, {"slow": 1.0, "fast": 1.0})
    assert trainer.rollbacks == 1
    trainer.epoch()
    torch.testing.assert_close(trainer.checkpoint_net.w_context, trainer.net.w_context, rtol=0, atol=0)


def test_with_no_averaging_the_checkpoint_is_the_last_weights():
    trainer, _ = tiny_trainer(replace(TINY, average_decay=0.0))
    trainer.epoch()
    assert trainer.checkpoint_net is trainer.net


@pytest.mark.parametrize("grace, smooth_frames", [(24, 12), (8, 20)])
def test_the_body_penalties_read_no_frame_of_a_run_past_those_the_trainer_filters(grace, smooth_frames):
    from bmpuppet.network.model import coordinate_range
    from bmpuppet.network.nets import TransitionFilter
    from bmpuppet.network.training.body import BodyLimits
    from bmpuppet.network.training.generator import GeneratorTrainer

    config = replace(TrainConfig(), hidden=16, filter_hidden=8, grace=grace, smooth_frames=smooth_frames)
    cycles = tiny_cycles()
    lo, hi = coordinate_range(cycles[n] for n in NAMES)
    targets = [2.0 * (cycles[n].reshape(len(cycles[n]), -1) - lo) / (hi - lo) - 1.0 for n in NAMES]
    body = BodyLimits(list(cycles.values()), lo, hi, config)
    trainer = GeneratorTrainer(NAMES, targets, body, TransitionFilter(config.filter_hidden), config,
                               torch.Generator().manual_seed(0))
    raw = torch.rand(5, trainer.steps + 1, 30, generator=torch.Generator().manual_seed(1)) * 2 - 1
    filtered = 0.9 * raw.roll(1, dims=1)
    kept = trainer.penalised + 1   # the frame shown before the run, then the frames filtered
    assert torch.equal(body.penalty(raw, filtered, 1), body.penalty(raw[:, :kept], filtered[:, :kept], 1))
    assert torch.equal(body.switch_roughness(raw, filtered), body.switch_roughness(raw[:, :kept], filtered[:, :kept]))


@pytest.mark.kernels
def test_a_tiny_set_is_learned_to_its_goal_as_oscillations():
    result = train(NAMES, tiny_cycles(), 24.0, TINY)
    assert result.reached_goal
    model = result.model
    goals = [r.goal for r in result.history]
    assert goals[0] == TINY.first_goal and goals[-1] == TINY.goal and goals == sorted(goals, reverse=True)
    osc = Oscillator(model, filter_passes=0)
    for name, cycle in tiny_cycles().items():
        osc.reset()
        osc.set_gait(name)
        frames = run_units(osc, 200)[-2 * len(cycle):, 0]
        target = model.to_units(cycle)
        mse, _ = best_phase(frames, target)
        # 176 frames past the 24 it was trained on, the run still follows its cycle: closer than a
        # quarter of a standstill at the cycle's mean. CPU kernel paths give 0.05 to 0.11 of it (slow)
        # and 0.02 (fast); a gait lost to a fixed point gives about 1.
        standstill = ((target - target.mean(axis=0)) ** 2).mean()
        assert mse < 0.25 * standstill, name
    meta = model.metadata
    assert meta["config"]["seed"] == 0 and meta["gaitset_sha256"] == gaitset_digest(NAMES, tiny_cycles())
    assert meta["torch_version"] == torch.__version__ and meta["final_goal_reached"]


def test_ctrl_c_returns_the_best_model_so_far():
    def interrupt(report):
        if report.epoch == 5:
            raise KeyboardInterrupt

    result = train(NAMES, tiny_cycles(), 24.0, replace(TINY, filter_epochs=5), on_epoch=interrupt)
    assert result.interrupted and not result.reached_goal
    assert len(result.history) == 5 and result.model.metadata["interrupted"]


@pytest.mark.kernels
def test_denoising_filter_pulls_noisy_frames_back_more_than_a_plain_one():
    cycles = tiny_cycles()
    # the noise alone (test_train_reach has the terms that keep the known frames)
    filtering = replace(TINY, max_epochs=1, filter_hidden=16, filter_epochs=1500, filter_clean_weight=0.0,
                        filter_reach_weight=0.0)
    plain = train(NAMES, cycles, 24.0, replace(filtering, filter_noise=0.0)).model
    noisy = train(NAMES, cycles, 24.0, replace(filtering, filter_noise=0.15)).model
    frames = np.concatenate([plain.to_units(c) for c in cycles.values()])
    perturbed = frames + np.random.default_rng(0).normal(0, 0.15, frames.shape)

    assert ((filter_pass(plain, frames) - frames) ** 2).mean() < 0.01
    error_plain = ((filter_pass(plain, perturbed) - frames) ** 2).mean()
    error_noisy = ((filter_pass(noisy, perturbed) - frames) ** 2).mean()
    assert error_noisy < 0.8 * error_plain < 0.8 * ((perturbed - frames) ** 2).mean()


def rigid_leg_cycles():
    """tiny_cycles with legs of fixed thigh and shank lengths (0.42 and 0.41 m) that swing."""
    cycles = tiny_cycles()
    for cycle in cycles.values():
        t = np.arange(len(cycle)) * 2 * np.pi / len(cycle)
        for side, shift in (("r", 0.0), ("l", np.pi)):
            hip, knee, ankle = (INDEX[f"{side}_{joint}"] for joint in ("hip", "knee", "ankle"))
            thigh = 0.6 * np.sin(t + shift)
            shank = thigh - 0.5 - 0.4 * np.cos(t + shift)
            cycle[:, knee] = cycle[:, hip] + 0.42 * np.stack([np.sin(thigh), -np.cos(thigh)], axis=1)
            cycle[:, ankle] = cycle[:, knee] + 0.41 * np.stack([np.sin(shank), -np.cos(shank)], axis=1)
    return cycles


@pytest.mark.kernels
def test_filter_bone_weight_keeps_the_legs_of_filtered_noisy_frames_at_length():
    cycles = rigid_leg_cycles()
    config = replace(TINY, max_epochs=1, filter_hidden=16, filter_noise=0.15, filter_epochs=1500,
                     filter_clean_weight=0.0, filter_reach_weight=0.0)   # the bone weight alone
    plain = train(NAMES, cycles, 24.0, config).model
    weighted = train(NAMES, cycles, 24.0, replace(config, filter_bone_weight=3.0)).model
    frames = np.concatenate([plain.to_units(c) for c in cycles.values()])
    perturbed = frames + np.random.default_rng(0).normal(0, 0.15, frames.shape)

    def legs(units):
        markers = plain.to_metres(units)
        return np.stack([np.linalg.norm(markers[:, INDEX[a]] - markers[:, INDEX[b]], axis=-1)
                         for a, b in (BONES[name] for name in LEG_BONES)], axis=1)

    twice = {name: filter_pass(model, filter_pass(model, perturbed))
             for name, model in (("plain", plain), ("weighted", weighted))}
    stretch = {name: np.abs(legs(output) / legs(frames) - 1.0).mean() for name, output in twice.items()}
    error = {name: ((output - frames) ** 2).mean() for name, output in twice.items()}
    assert stretch["weighted"] < 0.5 * stretch["plain"]
    assert error["weighted"] < 1.2 * error["plain"]


def test_train_file_refuses_an_existing_model_before_training(tmp_path):
    data = tmp_path / "set.npz"
    save_gaitset(GaitSet(NAMES, 24.0, tiny_cycles()), data, overwrite=False)
    out = tmp_path / "m.npz"
    train_file(data, out, replace(TINY, max_epochs=3, filter_epochs=3), overwrite=False)
    assert load_model(out).metadata["gaitset_file_sha256"]
    assert loss_curve_path(out).read_bytes().startswith(b"\x89PNG")
    before = out.read_bytes()
    calls = []
    with pytest.raises(OverwriteError, match="--force"):
        train_file(data, out, TINY, overwrite=False, on_epoch=calls.append)
    assert calls == [] and out.read_bytes() == before
