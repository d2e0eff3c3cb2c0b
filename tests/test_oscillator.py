"""The numpy runtime steps exactly the networks that were trained, without torch."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from bmpuppet.errors import InputError
from bmpuppet.network.model import save_model
from bmpuppet.network.nets import Generator, TransitionFilter, model_from_modules, modules_from_model
from bmpuppet.network.oscillator import Oscillator

torch.set_num_threads(1)
NAMES = ("walk_a", "walk_b", "run")


def random_model(hidden=40, filter_hidden=12, seed=3, gain=1.3):
    rng = torch.Generator().manual_seed(seed)
    generator = Generator(len(NAMES), hidden)
    generator.initialise(rng, context_gain=gain)
    torch.manual_seed(seed)
    filt = TransitionFilter(filter_hidden)
    lo = -np.linspace(0.2, 0.5, 30)
    return model_from_modules(generator, filt, NAMES, 24.0, lo, lo + np.linspace(0.3, 1.0, 30))


def torch_frames(model, schedule, passes):
    """Frame by frame through the torch modules: [(gait index, frames), ...] -> (N, 30) units."""
    generator, filt = modules_from_model(model)
    h = torch.zeros(1, model.hidden, dtype=torch.float64)
    frames = []
    with torch.no_grad():
        for gait, count in schedule:
            label = torch.nn.functional.one_hot(torch.tensor([gait]), len(NAMES)).double()
            for _ in range(count):
                (y, states), _ = generator(label, 1, h)
                h = states[:, -1]
                y = y[0, 0]
                for _ in range(passes):
                    y, _ = filt(y)
                frames.append(y.numpy().copy())
    return np.array(frames)


@pytest.mark.parametrize("passes", [0, 1, 2])
def test_numpy_oscillator_equals_torch_modules_over_1000_frames_with_a_switch(passes):
    model = random_model()
    schedule = [(0, 437), (2, 563)]
    expected = torch_frames(model, schedule, passes)
    osc = Oscillator(model, filter_passes=passes)
    got = []
    for gait, count in schedule:
        osc.set_gait(NAMES[gait])
        got += [osc.step() for _ in range(count)]
    got_units = model.to_units(np.array(got))
    assert np.abs(np.diff(expected[400:], axis=0)).max() > 1e-3, "the test model should move"
    np.testing.assert_allclose(got_units, expected, atol=1e-5, rtol=0)


def test_step_all_gives_raw_once_and_twice_filtered_of_the_same_frame():
    model = random_model()
    oscillators = [Oscillator(model, filter_passes=p) for p in (0, 1, 2)]
    combined = Oscillator(model)
    for _ in range(50):
        raw, once, twice = combined.step_all()
        for osc, expected in zip(oscillators, (raw, once, twice)):
            np.testing.assert_allclose(osc.step(), expected, atol=1e-12)
    assert raw.shape == (15, 2)


def test_reset_replays_the_same_frames_and_state_can_be_restored():
    osc = Oscillator(random_model())
    osc.set_gait("run")
    first = [osc.step() for _ in range(30)]
    saved = osc.state
    later = [osc.step() for _ in range(10)]
    osc.reset()
    np.testing.assert_array_equal(np.array([osc.step() for _ in range(30)]), np.array(first))
    osc.state = saved
    np.testing.assert_array_equal(np.array([osc.step() for _ in range(10)]), np.array(later))


def test_blend_is_normalised_and_equals_the_mixed_label_drive():
    model = random_model()
    osc = Oscillator(model, filter_passes=0)
    osc.set_blend({"walk_a": 3.0, "run": 1.0})
    np.testing.assert_allclose(osc.label, [0.75, 0.0, 0.25])
    h = np.tanh(model.w_label @ np.array([0.75, 0.0, 0.25]) + model.b_hidden)
    np.testing.assert_allclose(model.to_units(osc.step()), np.tanh(model.w_out @ h + model.b_out), atol=1e-12)


@pytest.mark.parametrize("weights, words", [({"hop": 1.0}, "unknown gait 'hop'"),
                                            ({"run": -1.0}, ">= 0"),
                                            ({"run": 0.0}, "zero")])
def test_bad_labels_are_input_errors_and_leave_the_label_alone(weights, words):
    osc = Oscillator(random_model())
    osc.set_gait("walk_b")
    with pytest.raises(InputError, match=words):
        osc.set_blend(weights)
    np.testing.assert_array_equal(osc.label, [0.0, 1.0, 0.0])


@pytest.mark.parametrize("passes", [3, -1, 1.5, True])
def test_filter_passes_outside_0_to_2_are_refused(passes):
    osc = Oscillator(random_model())
    with pytest.raises(ValueError, match="0, 1 or 2"):
        osc.filter_passes = passes
    assert osc.filter_passes == 2


def test_runtime_loads_a_model_file_without_importing_torch(tmp_path):
    save_model(random_model(), tmp_path / "m.npz", overwrite=False)
    code = ("import sys; from bmpuppet.network.oscillator import Oscillator; "
            f"o = Oscillator.from_file({str(tmp_path / 'm.npz')!r}); o.set_gait('run'); o.step(); "
            "assert 'torch' not in sys.modules, 'torch was imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_run_batch_equals_each_run_stepped_alone_and_leaves_the_oscillator_alone():
    model = random_model()
    osc = Oscillator(model)
    osc.set_gait("run")
    starts = np.random.default_rng(1).uniform(-1, 1, (4, model.hidden))
    outputs, last = osc.run_batch(starts, 60)
    raw_only, _ = osc.run_batch(starts, 60, filter_passes=0)
    assert outputs.shape == (60, 4, 3, 30) and raw_only.shape == (60, 4, 1, 30)
    np.testing.assert_array_equal(osc.state, np.zeros(model.hidden))
    for run, start in enumerate(starts):
        alone = Oscillator(model)
        alone.set_gait("run")
        alone.state = start
        expected = np.array([alone.step_units() for _ in range(60)])
        np.testing.assert_allclose(outputs[:, run], expected, atol=1e-12, rtol=0)
        np.testing.assert_allclose(raw_only[:, run, 0], expected[:, 0], atol=1e-12, rtol=0)
        np.testing.assert_allclose(last[run], alone.state, atol=1e-12, rtol=0)
    assert np.abs(np.diff(outputs[:, :, 0], axis=0)).max() > 1e-3, "the test model should move"


def test_run_batch_with_one_label_per_run_equals_each_blend_stepped_alone():
    model = random_model()
    osc = Oscillator(model)
    osc.set_gait("walk_a")
    blends = [{"walk_a": 0.25, "run": 0.75}, {"walk_b": 1.0}, {"walk_a": 0.5, "walk_b": 0.2, "run": 0.3}]
    labels = np.array([[b.get(name, 0.0) for name in NAMES] for b in blends])
    outputs, _ = osc.run_batch(np.zeros((3, model.hidden)), 40, labels=labels)
    np.testing.assert_array_equal(osc.label, [1.0, 0.0, 0.0])
    for run, blend in enumerate(blends):
        alone = Oscillator(model)
        alone.set_blend(blend)
        expected = np.array([alone.step_units() for _ in range(40)])
        np.testing.assert_allclose(outputs[:, run], expected, atol=1e-12, rtol=0)
    assert np.abs(outputs[:, 0] - outputs[:, 1]).max() > 1e-3, "the labels should make the runs differ"


def test_advance_batch_ends_in_the_very_states_run_batch_ends_in():
    model = random_model()
    osc = Oscillator(model)
    osc.set_gait("walk_b")
    starts = np.random.default_rng(3).uniform(-1, 1, (3, model.hidden))
    labels = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(osc.advance_batch(starts, 50), osc.run_batch(starts, 50)[1])
    np.testing.assert_array_equal(osc.advance_batch(starts, 50, labels=labels),
                                  osc.run_batch(starts, 50, filter_passes=0, labels=labels)[1])
    with pytest.raises(InputError, match="labels must have shape"):
        osc.advance_batch(starts, 5, labels=labels[:2])


def test_run_batch_refuses_states_or_labels_of_the_wrong_size():
    osc = Oscillator(random_model())
    with pytest.raises(InputError, match="hidden states"):
        osc.run_batch(np.zeros((2, 7)), 5)
    with pytest.raises(InputError, match="labels must have shape"):
        osc.run_batch(np.zeros((2, 40)), 5, labels=np.ones((3, 3)) / 3)


def test_a_preview_carried_on_from_where_it_ended_is_the_frames_the_oscillator_then_makes():
    from bmpuppet.assets import DEFAULT_MODEL
    from bmpuppet.network.model import load_model
    osc = Oscillator(load_model(DEFAULT_MODEL), filter_passes=2)          # it oscillates
    osc.set_gait("run")
    for _ in range(50):
        osc.step()
    first, after = osc.preview_from(osc.state, 3)
    rest, _ = osc.preview_from(after, 4)
    made = np.array([osc.step() for _ in range(7)])
    np.testing.assert_allclose(np.concatenate([first, rest]), made, atol=1e-12, rtol=0)
    assert np.abs(np.diff(made, axis=0)).max() > 1e-3             # the frames move: the test can fail
