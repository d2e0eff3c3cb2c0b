"""Free runs under mixtures of two gait labels, charged only for what a body forbids.

The data hold no gait between two gaits, and no posture is named for one: a blend run is never
scored against frames. It pays for thighs and shanks that leave their length (the weighted mean
of the two gaits' lengths), for markers faster than the faster gait allows, and, after the grace
period, for output that does not repeat with a period between the two gaits' periods (strictly
between near the middle of the mixture, where a jog lies between a walk and a run), and for
frames that do not come back to a posture the run showed at that weight before (the
evaluation's recurrence, which a stride of a fractional number of frames meets and a run that
slips from its stride now and then does not). What cycle the network settles into is its own.
Each pair of gaits has `blend_runs` runs that go on from where they got to in the previous
epoch, each at a weight drawn from its own stratum of (0, 1) and held for `blend_hold_epochs`
epochs: the cycle a blend keeps for thousands of frames is then trained, as for a gait, where a
weight drawn afresh every epoch trains only the first frames after a change of weight.
"""

from __future__ import annotations

from collections.abc import Sequence

from bmpuppet.network.blend_evaluation import RECURRENCE_FRAMES, recurrence_gap
from bmpuppet.network.training.body import BodyLimits
from bmpuppet.network.training.config import TrainConfig

STRICT_BAND = 0.25  # within this of an even mixture, the period must lie strictly between


class BlendRuns:
    """The blend runs of every pair of gaits: their labels, start states and penalty."""

    def __init__(self, lengths: Sequence[int], body: BodyLimits, config: TrainConfig, rng) -> None:
        import torch

        self.torch = torch
        self.body = body
        self.config = config
        self.rng = rng
        self.lengths = list(lengths)
        pairs = [(a, b) for a in range(len(lengths)) for b in range(a + 1, len(lengths))]
        self.pairs = [pair for pair in pairs for _ in range(config.blend_runs)]
        self.strata = torch.tensor([float(k) for _ in pairs for k in range(config.blend_runs)])
        self.states = None
        self.weights = torch.zeros(len(self.pairs))
        self.gaps = [recurrence_gap(self.lengths[a], self.lengths[b]) for a, b in self.pairs]
        self.past = None  # (B, frames, 30) raw outputs of the runs since their weight was drawn, detached
        self.epochs = 0

    def __len__(self) -> int:
        return len(self.pairs)

    def restart(self) -> None:
        """Start every run afresh from its first gait's cycle (after a rollback of the weights)."""
        self.states = self.past = None

    def starts(self, cycle_states: Sequence) -> tuple:
        """(states (B, hidden), labels (B, gaits)) of this epoch's blend runs: each run goes on
        from its last state (at first, from a random phase of its first gait's cycle), at a
        weight drawn afresh every blend_hold_epochs epochs."""
        torch = self.torch
        if self.states is None:
            picks = [int(torch.randint(len(cycle_states[a]), (1,), generator=self.rng)) for a, _ in self.pairs]
            self.states = torch.stack([cycle_states[a][p] for (a, _), p in zip(self.pairs, picks)])
        if self.epochs % self.config.blend_hold_epochs == 0:
            draw = torch.rand(len(self.pairs), generator=self.rng)
            self.weights = (self.strata + draw) / self.config.blend_runs
            self.past = None
        self.epochs += 1
        labels = torch.zeros(len(self.pairs), len(self.lengths))
        for run, (a, b) in enumerate(self.pairs):
            labels[run, a] = 1.0 - self.weights[run]
            labels[run, b] = self.weights[run]
        return self.states, labels

    def penalty(self, shown, outputs, hidden_states, filt):
        """Bodily and rhythmic cost of the blend runs: `shown` (B, 30) the frame before each run,
        `outputs` (B, T, 30) raw, `hidden_states` (B, T, hidden); keeps the last states, and, with a
        recurrence cost, the outputs since the weight was drawn (up to RECURRENCE_FRAMES)."""
        torch, config, body = self.torch, self.config, self.body
        self.states = hidden_states[:, -1].detach()
        frames = torch.cat([shown[:, None], outputs], dim=1)
        markers = body.markers(filt(filt(frames)[0])[0])
        w = self.weights[:, None, None]
        first = torch.stack([body.bone_lengths[a] for a, _ in self.pairs])[:, None]
        second = torch.stack([body.bone_lengths[b] for _, b in self.pairs])[:, None]
        limits = torch.tensor([max(body.move_limits[a], body.move_limits[b]) for a, b in self.pairs])
        stretched, too_fast = body.limit_terms(markers, (1.0 - w) * first + w * second, limits[:, None, None])
        repeat = self._repeat_errors(outputs[:, config.grace:]).mean()
        cost = (config.blend_bone_weight * stretched + config.blend_move_weight * too_fast
                + config.blend_repeat_weight * repeat)
        if config.blend_recurrence_weight:
            if self.past is not None:
                cost = cost + config.blend_recurrence_weight * self._recurrence_errors(outputs).mean()
            past = outputs.detach() if self.past is None else torch.cat([self.past, outputs.detach()], dim=1)
            self.past = past[:, -RECURRENCE_FRAMES:]
        return cost

    def _recurrence_errors(self, outputs):
        """(B,) the mean over each run's frames (B, T, 30) of the smallest mean squared difference
        to a frame of the same run in the evaluation's RECURRENCE_FRAMES before it, at least half
        the shorter gait's cycle earlier (the frames of earlier epochs at this weight included):
        what `evaluate` asks of a blend that settles, whatever its period in frames."""
        torch = self.torch
        run = torch.cat([self.past, outputs], dim=1)
        squares = (run ** 2).sum(dim=2)
        held = self.past.shape[1]
        distances = squares[:, held:, None] + squares[:, None, :] - 2.0 * outputs @ run.transpose(1, 2)
        now = torch.arange(outputs.shape[1])[:, None] + held
        then = torch.arange(run.shape[1])[None, :]
        gaps = torch.tensor(self.gaps)[:, None, None]
        allowed = (then <= now - gaps) & (then >= now - RECURRENCE_FRAMES)
        nearest = distances.masked_fill(~allowed, float("inf")).min(dim=2).values
        return nearest.clamp(min=0.0).mean(dim=1) / outputs.shape[2]

    def _repeat_errors(self, scored):
        """(B,) the smallest mean squared self-difference of each run's scored frames (B, W, 30)
        over the periods it may have."""
        torch = self.torch
        bounds = []
        for run, (a, b) in enumerate(self.pairs):
            low, high = sorted((self.lengths[a], self.lengths[b]))
            if low < high - 1 and abs(float(self.weights[run]) - 0.5) < STRICT_BAND:
                low, high = low + 1, high - 1
            bounds.append((low, high))
        periods = range(min(low for low, _ in bounds), max(high for _, high in bounds) + 1)
        errors = torch.stack([((scored[:, p:] - scored[:, :-p]) ** 2).mean(dim=(1, 2)) for p in periods], dim=1)
        allowed = torch.tensor([[low <= p <= high for p in periods] for low, high in bounds])
        return errors.masked_fill(~allowed, float("inf")).min(dim=1).values
