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
    shanks differ in length from those of the frame it reconstructs costs extra.
    """
    import torch

    from bmpuppet.network.nets import TransitionFilter

    filt = TransitionFilter(config.filter_hidden)
    if start is not None:
        load_filter(filt, start)
    target = torch.as_tensor(frames, dtype=torch.float32)
    target_lengths = body.leg_lengths(target)
    optimiser = adam(filt.parameters(), 3e-3)
    try:
        for _ in range(config.filter_epochs):
            noisy = target + config.filter_noise * torch.randn(target.shape, generator=rng)
            output, loss = filt(noisy, target)
            if config.filter_bone_weight:
                stretch = body.leg_lengths(output) / target_lengths - 1.0
                loss = loss + config.filter_bone_weight * stretch.pow(2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    except KeyboardInterrupt:
        return filt.requires_grad_(False), True
    return filt.requires_grad_(False), False
