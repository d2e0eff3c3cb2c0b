"""Training the Transition Filter: an auto-associator of every data frame of every gait."""

from __future__ import annotations

import numpy as np

from bmpuppet.network.training.body import BodyLimits
from bmpuppet.network.training.config import TrainConfig
from bmpuppet.network.training.optim import adam
from bmpuppet.network.training.start import load_filter


def train_filter(frames: np.ndarray, config: TrainConfig, rng, body: BodyLimits, start=None):
    """Auto-associate every frame of every gait, optionally from noisy inputs (denoising);
    from `start`'s filter when given (a Model); returns the filter and whether Ctrl-C (or a stop
    signal) cut its training short.

    A denoiser returns a blend of the known postures near its input, and a blend of postures
    has shorter bones than any of them; with filter_bone_weight, an output whose thighs and
    shanks differ in length from those of the frame it reconstructs costs extra. It also pulls
    a gait's extreme postures inward (the mean of the postures near an extreme lies inside it),
    so a gait plays smaller than its capture: _keep_known_frames asks it to leave them be.
    """
    import torch

    from bmpuppet.network.nets import TransitionFilter

    filt = TransitionFilter(config.filter_hidden)
    if start is not None:
        load_filter(filt, start)
    target = torch.as_tensor(frames, dtype=torch.float32)
    target_lengths = body.leg_lengths(target)
    optimiser = adam(filt.parameters(), 3e-3)
    bounds = np.cumsum([0, *body.cycle_lengths])
    spans = list(zip(bounds[:-1], bounds[1:]))  # each gait's frames in `frames`
    try:
        for _ in range(config.filter_epochs):
            noisy = target + config.filter_noise * torch.randn(target.shape, generator=rng)
            output, loss = filt(noisy, target)
            if config.filter_clean_weight or config.filter_reach_weight:
                loss = _keep_known_frames(loss, filt, target, spans, body, config)
            if config.filter_bone_weight:
                stretch = body.leg_lengths(output) / target_lengths - 1.0
                loss = loss + config.filter_bone_weight * stretch.pow(2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    except KeyboardInterrupt:
        return filt.requires_grad_(False), True
    return filt.requires_grad_(False), False


def _keep_known_frames(loss, filt, target, spans, body: BodyLimits, config: TrainConfig):
    """`loss` plus the cost of moving the data's own frames: once and twice filtered against
    themselves (filter_clean_weight), and each gait's reach over them against the data's
    (filter_reach_weight; BodyLimits.reach_cost, summed over gaits and both passes). Noisy
    frames are still pulled toward the known postures; the known postures stay where they are."""
    once = filt(target)[0]
    twice = filt(once)[0]
    loss = loss + config.filter_clean_weight * ((once - target).pow(2).mean() + (twice - target).pow(2).mean())
    return loss + config.filter_reach_weight * sum(
        body.reach_cost(frames[a:b], g) for frames in (once, twice) for g, (a, b) in enumerate(spans))
