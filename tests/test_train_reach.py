"""Training keeps each gait's reach: the cost of a range that falls short, worked out by hand,
and a filter that leaves the data's own frames where a plain denoiser pulls them in."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from test_train import NAMES, TINY, filter_pass, tiny_cycles

from bmpuppet.markers import INDEX
from bmpuppet.network.measures import REACH_MARKERS, reach
from bmpuppet.network.model import coordinate_range
from bmpuppet.network.training.body import BodyLimits
from bmpuppet.network.training.train import train


def swinging(ankle_range: float, frames: int = 24) -> np.ndarray:
    """Markers at rest but the right ankle, which swings fore-aft over the range given (metres),
    sinusoidally (frames a multiple of 4 reach both peaks), and the left wrist, up and down 0.2 m."""
    markers = np.zeros((frames, 15, 2))
    phase = np.sin(2 * np.pi * np.arange(frames) / frames)
    markers[:, INDEX["r_ankle"], 0] = 0.5 * ankle_range * phase
    markers[:, INDEX["l_wrist"], 1] = 1.0 + 0.1 * phase
    return markers


def body_of(cycle: np.ndarray) -> tuple[BodyLimits, np.ndarray, np.ndarray]:
    lo, hi = coordinate_range([cycle])
    return BodyLimits([cycle], lo, hi, TINY), lo, hi


def units(markers: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(2.0 * (markers.reshape(len(markers), -1) - lo) / (hi - lo) - 1.0, dtype=torch.float32)


@pytest.mark.parametrize("ankle, expected", [
    (0.4, 0.0),                                   # the data's own ranges
    (0.395, 0.0),                                 # 5 mm short: within half of the 12 mm allowed
    (0.36, (0.04 / 0.012 - 0.5) ** 2 / 16),       # 4 cm short of 0.4 m, 3% of which is 12 mm
    (0.46, (0.06 / 0.012 - 0.5) ** 2 / 16),       # too long costs as too short
])
def test_a_range_short_of_the_datas_costs_its_gap_past_half_the_tolerance_squared(ankle, expected):
    # 8 markers x 2 axes = 16 ranges; every other range is 0, as in the data; the wrist's 0.2 m
    # swing is the data's, so only the ankle's range can cost
    body, lo, hi = body_of(swinging(0.4))
    cost = float(body.reach_cost(units(swinging(ankle, frames=32), lo, hi), 0))
    assert len(REACH_MARKERS) == 8 and cost == pytest.approx(expected, rel=1e-4, abs=1e-9)


def test_the_reach_cost_is_averaged_over_the_runs_of_a_batch():
    body, lo, hi = body_of(swinging(0.4))
    short, full = units(swinging(0.36), lo, hi), units(swinging(0.4), lo, hi)
    both = float(body.reach_cost(torch.stack([short, full]), 0))
    assert both == pytest.approx(0.5 * float(body.reach_cost(short, 0)), rel=1e-5)


@pytest.mark.kernels
def test_a_filter_that_keeps_the_known_frames_leaves_each_gaits_reach_nearer_the_datas_than_a_plain_denoiser():
    cycles = tiny_cycles()
    # the tiny set's 14 frames weigh each range more than a real set's hundreds: a higher reach weight
    filtering = replace(TINY, max_epochs=1, filter_hidden=16, filter_epochs=1500, filter_noise=0.2,
                        filter_reach_weight=0.03, reach_weight=0.0)
    plain = train(NAMES, cycles, 24.0, replace(filtering, filter_clean_weight=0.0, filter_reach_weight=0.0)).model
    keeping = train(NAMES, cycles, 24.0, filtering).model

    def worst_gap(model):
        gaps = []
        for cycle in cycles.values():
            frames = model.to_units(cycle)
            twice = filter_pass(model, filter_pass(model, frames))
            gaps.append(reach(model.to_metres(twice), cycle)[0])
        return max(gaps)

    # this machine's kernels: 1.64 against 6.42 (1 is evaluate's limit)
    assert worst_gap(keeping) < 0.5 * worst_gap(plain) and worst_gap(plain) > 3.0


@pytest.mark.kernels
def test_a_generator_paying_for_reach_swings_its_long_run_nearer_the_datas_range():
    from bmpuppet.network.evaluation import run_units
    from bmpuppet.network.oscillator import Oscillator

    cycles = tiny_cycles()
    config = replace(TINY, filter_clean_weight=0.0, filter_reach_weight=0.0)   # the generator's term alone

    def worst_gap(reach_weight):
        model = train(NAMES, cycles, 24.0, replace(config, reach_weight=reach_weight)).model
        osc = Oscillator(model, filter_passes=0)
        gaps = []
        for name, cycle in cycles.items():
            osc.reset()
            osc.set_gait(name)
            gaps.append(reach(model.to_metres(run_units(osc, 400)[-4 * len(cycle):, 0]), cycle)[0])
        return max(gaps)

    # the raw output 400 frames on; on the CPU kernel paths, 0.53 to 1.02 with the reach term
    # against 4.64 to 5.07 without (1 is evaluate's limit)
    paying, not_paying = worst_gap(0.1), worst_gap(0.0)
    assert paying < 0.5 * not_paying and not_paying > 3.0
