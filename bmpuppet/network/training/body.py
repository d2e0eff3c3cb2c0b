"""What no body can do, as differentiable penalties: bones that stretch, markers that jump.

Both the filter and the generator pay for these; they name no posture, so they add no target
for the frames between gaits (the transitions stay emergent).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bmpuppet.markers import BONES, INDEX
from bmpuppet.motion.cycles import frame_steps
from bmpuppet.network.measures import REACH_FLOOR_M, REACH_INDEX, REACH_TOLERANCE
from bmpuppet.network.training.config import TrainConfig


def phase_candidates(cycle, frames: int):
    """(P, frames, 30): the cycle (a (P, 30) array or tensor) started at each of its P phases,
    repeated to `frames` long."""
    length = len(cycle)
    index = (np.arange(length)[:, None] + np.arange(frames)[None, :]) % length
    return cycle[index]


class BodyLimits:
    """Penalties for frames no body could show: a marker faster than the gait ever moves, or a
    thigh or shank that stretches. They apply to the grace period of every run from another
    state and name no posture, so they add no target for the path between gaits."""

    def __init__(self, cycles_metres: Sequence[np.ndarray], lo: np.ndarray, hi: np.ndarray,
                 config: TrainConfig) -> None:
        import torch

        self.torch = torch
        self.config = config
        self.lo = torch.as_tensor(lo, dtype=torch.float32)
        self.half_span = torch.as_tensor(0.5 * (hi - lo), dtype=torch.float32)
        self.move_limits = [config.move_margin * float(frame_steps(c).max()) for c in cycles_metres]
        self.bones = [(INDEX[a], INDEX[b]) for a, b in (BONES[n] for n in ("thigh_r", "shank_r", "thigh_l", "shank_l"))]
        self.cycle_lengths = [len(c) for c in cycles_metres]
        self.reach_ranges = [torch.as_tensor(np.ptp(np.asarray(c)[:, REACH_INDEX], axis=0), dtype=torch.float32)
                             for c in cycles_metres]
        self.bone_lengths = [torch.as_tensor(self._lengths(torch.as_tensor(c, dtype=torch.float32)).mean(dim=0))
                             for c in cycles_metres]

    def _lengths(self, markers):
        return self.torch.stack([(markers[..., a, :] - markers[..., b, :]).norm(dim=-1) for a, b in self.bones], dim=-1)

    def reach_cost(self, frames, gait: int):
        """How far the fore-aft and vertical ranges of the reach markers over frames (..., T, 30)
        fall from gait's data cycle's, beyond half evaluate's reach tolerance (as a share of it),
        squared and averaged."""
        markers = self.markers(frames)[..., REACH_INDEX, :]
        ranges = markers.amax(dim=-3) - markers.amin(dim=-3)
        data = self.reach_ranges[gait]
        allowed = self.torch.clamp(REACH_TOLERANCE * data, min=REACH_FLOOR_M)
        return self.torch.relu((ranges - data).abs() / allowed - 0.5).pow(2).mean()

    def markers(self, frames):
        """Frames (..., 30) in [-1, 1] units -> markers (..., 15, 2) in metres."""
        return (self.lo + (frames + 1.0) * self.half_span).reshape(*frames.shape[:-1], -1, 2)

    def leg_lengths(self, frames):
        """(..., 4) thigh and shank lengths (metres) of frames (..., 30) in [-1, 1] units."""
        return self._lengths(self.markers(frames))

    def limit_terms(self, markers, lengths, move_limit):
        """(stretch, speed) penalties of marker runs (B, T, 15, 2) whose first frame is the one
        shown before the run: thighs and shanks beyond bone_margin of `lengths` ((4,) or (B, 1, 4)
        metres), moves beyond `move_limit` (a number, or (B, 1, 1) metres). Summed over frames
        and markers (one bad frame in a run must count), averaged over runs."""
        torch, config = self.torch, self.config
        stretch = (self._lengths(markers[:, 1:]) / lengths - 1.0).abs()
        stretched = torch.relu(stretch - config.bone_margin).pow(2).sum(dim=(1, 2)).mean()
        moves = (markers[:, 1:] - markers[:, :-1]).norm(dim=-1)
        too_fast = torch.relu(moves - move_limit).pow(2).sum(dim=(1, 2)).mean()
        return stretched, too_fast

    def penalty(self, raw, filtered, gait: int):
        """raw and twice-filtered frames (B, T, 30) in [-1, 1] units, the first being the frame
        shown before the run.

        Only the grace period counts, where the transition is (later frames are scored against
        the cycle, and limits there would fight the fit). Speed and stretch of the filtered
        frames count as in limit_terms; the smoothness term asks that the filter lower a run's
        peak frame-to-frame change rather than raise it.
        """
        config = self.config
        markers = self.markers(filtered[:, :config.grace + 1])
        raw_markers = self.markers(raw[:, :config.grace + 1])
        stretched, too_fast = self.limit_terms(markers, self.bone_lengths[gait], self.move_limits[gait])
        rough = self._rougher(raw_markers, markers, config.smooth_ratio)
        return config.move_weight * too_fast + config.bone_weight * stretched + config.smooth_weight * rough

    def switch_roughness(self, raw, filtered):
        """For runs from another gait's state (same layout as penalty): the evaluation's measure
        at every switch phase, the peak frame-to-frame change in [-1, 1] units over the
        smooth_frames after the switch, filtered against switch_smooth_ratio times raw."""
        config = self.config
        window = config.smooth_frames + 1
        return config.switch_smooth_weight * self._rougher(raw[:, :window], filtered[:, :window],
                                                           config.switch_smooth_ratio)

    def _rougher(self, raw, filtered, ratio: float):
        """How far the filtered runs' peak frame-to-frame change (the mean absolute change over
        all coordinates, at its largest frame) exceeds `ratio` times the raw runs' one, squared
        and averaged over runs; raw and filtered are (B, T, ...)."""
        def peak(frames):
            return (frames[:, 1:] - frames[:, :-1]).abs().mean(dim=tuple(range(2, frames.dim()))).amax(dim=1)

        return self.torch.relu(peak(filtered) - ratio * peak(raw)).pow(2).mean()
