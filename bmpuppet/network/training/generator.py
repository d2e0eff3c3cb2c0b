"""Training the generator: free-running runs of every gait from many starts, the adaptive goal.

Each run of a gait starts from rest, from a hidden state that another gait passes through,
from a perturbed state of its own cycle, or where its long free run got to in the previous
epoch, and is scored only after a grace period against the target cycle at its best phase.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from bmpuppet.network.evaluation import SETTLE_LIMIT
from bmpuppet.network.training.blends import BlendRuns
from bmpuppet.network.training.body import BodyLimits, phase_candidates
from bmpuppet.network.training.config import TrainConfig
from bmpuppet.network.training.optim import adam, clip_gradients, moving_average, snapshot
from bmpuppet.network.training.start import load_generator

if TYPE_CHECKING:
    from bmpuppet.network.nets import Generator


class GeneratorTrainer:
    """One optimiser and the bookkeeping of starts, goal and best checkpoint."""

    def __init__(self, names: Sequence[str], targets: Sequence[np.ndarray], body: BodyLimits, filt,
                 config: TrainConfig, rng, start=None) -> None:
        import torch

        from bmpuppet.network.nets import Generator

        self.body = body
        self.filt = filt
        self.torch = torch
        self.names = tuple(names)
        self.config = config
        self.rng = rng
        self.lengths = [len(t) for t in targets]
        self.steps = config.grace + config.scored_frames
        # the frames of a run (after the one shown before it) that the body penalties read: the
        # filter runs over these only, a third of a run
        self.penalised = max(config.grace, config.smooth_frames)
        self.candidates = [torch.as_tensor(phase_candidates(t, config.scored_frames), dtype=torch.float32)
                           for t in targets]
        self.from_rest = [torch.as_tensor(phase_candidates(t, self.steps)[0], dtype=torch.float32)
                          for t in targets]
        self.net = Generator(len(names), config.hidden)
        self.net.initialise(rng, config.context_gain)
        if start is not None:   # a Model to start from (train --from): start.py
            load_generator(self.net, start, names)
        self.optimiser = adam(self.net.parameters(), config.learning_rate)
        self.averaged = moving_average(self.net, config.average_decay) if config.average_decay else None
        self.cycle_states: list | None = None
        self.steady_states: list | None = None  # where each gait's long free run has got to
        self.steady_cycles: list | None = None  # the last cycle of each long free run (outputs)
        self.goal = config.first_goal
        self.best_score = float("inf")
        self.best_state = snapshot(self.net.state_dict())
        self.best_optimiser = snapshot(self.optimiser.state_dict())
        self.rollbacks = 0
        self.switch_weights: dict[tuple[str, str], float] = {}
        self.unsettled: set[tuple[str, str]] = set()  # (target, "from:<source>") failing the last check
        self.blends = BlendRuns(self.lengths, body, config, rng) if config.blend_runs and len(names) > 1 else None
        self.blending = False

    def note_switches(self, evaluation) -> None:
        """Remember which switches failed to settle in the last check: their runs pay the settle
        cost (settle_weight); with reweigh_switches their weight also doubles (up to 8x) for
        each failed check and falls back toward 1 once they pass."""
        self.unsettled = set()
        for switch in evaluation.switches:
            key = (switch.target, f"from:{switch.source}")
            failed = switch.worst is None or switch.worst > SETTLE_LIMIT
            if failed:
                self.unsettled.add(key)
            if self.config.reweigh_switches:
                weight = self.switch_weights.get(key, 1.0)
                self.switch_weights[key] = min(8.0, 2.0 * weight) if failed else max(1.0, 0.5 * weight)

    def _starts(self):
        """Per gait: start states, each part named (rest, from:<other gait>, noise, steady)."""
        torch, config = self.torch, self.config
        groups = []
        for g in range(len(self.names)):
            parts = [("rest", torch.zeros(1, config.hidden))]
            if self.cycle_states is not None and self.attracting:
                for o, states in enumerate(self.cycle_states):
                    if o != g:
                        pick = torch.randperm(len(states), generator=self.rng)[:config.phase_samples]
                        parts.append((f"from:{self.names[o]}", states[pick]))
                own = self.cycle_states[g]
                pick = torch.randint(len(own), (config.noise_starts,), generator=self.rng)
                noise = torch.randn(config.noise_starts, config.hidden, generator=self.rng) * config.start_noise
                parts.append(("noise", (own[pick] + noise).clamp(-1.0, 1.0)))
                if config.steady_runs:
                    steady = own[-1:] if self.steady_states is None else self.steady_states[g]
                    parts.append(("steady", steady))
            groups.append(parts)
        return groups

    def epoch(self) -> tuple[dict[str, float], dict[str, float], float]:
        """One gradient step over every gait and start; returns per-gait (mse, worst) and the loss.

        A gait's mse, which the goal is about, is that of its run from rest (the paper's fit);
        its worst is the worst single run from rest, from another gait's state or of its long
        free run. Every part (rest, each other gait's states, noisy own states, the long run) below
        the goal weighs less. Until the attractor phase the run from rest is scored at a fixed
        phase from its first frame, which is what gets the oscillation going; after it, like every
        other start, at its best phase after the grace period.
        """
        from bmpuppet.network.nets import best_phase_mse

        torch, config = self.torch, self.config
        groups = self._starts()
        starts = torch.cat([states for parts in groups for _, states in parts])
        sizes = [sum(len(states) for _, states in parts) for parts in groups]
        labels = torch.cat([torch.nn.functional.one_hot(torch.full((n,), g), len(self.names)).float()
                            for g, n in enumerate(sizes)])
        if self.blending:
            blend_starts, blend_labels = self.blends.starts(self.cycle_states)
            starts, labels = torch.cat([starts, blend_starts]), torch.cat([labels, blend_labels])
        (outputs, hidden_states), _ = self.net(labels, self.steps, starts)
        total = outputs.new_zeros(())
        mse, worst, new_cycle_states, new_steady_states, new_steady_cycles = {}, {}, [], [], []
        offset = 0
        net = self.net
        shown = torch.tanh(starts @ net.w_out.T + net.b_out)
        for g, parts in enumerate(groups):
            name = self.names[g]
            n = sizes[g]
            if n > 1 and (config.move_weight or config.bone_weight or config.smooth_weight):
                frames = torch.cat([shown[offset + 1:offset + n, None],
                                    outputs[offset + 1:offset + n, :self.penalised]], dim=1)
                filtered = self.filt(self.filt(frames)[0])[0]
                total = total + self.body.penalty(frames, filtered, g)
                switched = sum(len(states) for part, states in parts if part.startswith("from:"))
                if self.finishing and switched:  # the filter smooths every switch phase, not one
                    total = total + self.body.switch_roughness(frames[:switched], filtered[:switched])
            new_cycle_states.append(hidden_states[offset, -self.lengths[g]:].detach())
            worst[name] = 0.0
            for part, states in parts:
                n = len(states)
                if part == "rest" and not self.attracting:
                    losses = torch.mean((outputs[offset] - self.from_rest[g]) ** 2)[None]
                else:
                    losses = best_phase_mse(outputs[offset:offset + n, config.grace:], self.candidates[g])
                mean = losses.mean()
                value = float(mean.detach())
                if part.startswith("from:") and self.finishing and config.worst_weight:
                    mean = mean + config.worst_weight * losses.max()
                if part == "rest":
                    mse[name] = value
                boost = self.switch_weights.get((name, part), 1.0)
                if part == "steady":
                    new_steady_states.append(hidden_states[offset:offset + 1, -1].detach())
                    new_steady_cycles.append(outputs[offset, -self.lengths[g]:].detach())
                    if config.reach_weight:
                        total = total + config.reach_weight * self._reach_cost(g, outputs[offset, config.grace:])
                elif part != "rest" and self.steady_cycles is not None:
                    total = total + boost * self._own_cycle_cost(g, (name, part) in self.unsettled,
                                                                 outputs[offset:offset + n, config.grace:])
                if part != "noise":
                    worst[name] = max(worst[name], float(losses.max().detach()))
                met = 1.0 if self.blending else config.met_weight  # the blend stage must not buy blends with fit
                total = total + boost * (1.0 if value > self.goal else met) * mean
                offset += n
        if self.blending:
            total = total + self.blends.penalty(shown[offset:], outputs[offset:], hidden_states[offset:], self.filt)
        self.optimiser.zero_grad()
        total.backward()
        clip_gradients(self.net.parameters(), 1.0)
        self.optimiser.step()
        if self.averaged is not None:
            self.averaged.update_parameters(self.net)
        self.cycle_states = new_cycle_states
        self.steady_states = new_steady_states or None
        self.steady_cycles = new_steady_cycles or None
        return mse, worst, float(total.detach())

    def _own_cycle_cost(self, g: int, unsettled: bool, scored):
        """How far the scored frames of runs from other states lie from the cycle that the gait's
        own long free run follows (MSE at the best phase): one attractor per gait, not several.

        The runs of a switch that failed the last check (`unsettled`) also pay, with
        settle_weight, for each of their frames from the evaluation's settle limit on that is
        still further than settle_margin from that cycle: a run that drifts slowly onto a nearby
        cycle keeps most frames close, so the mean barely sees it, while `evaluate` finds it
        unsettled hundreds of frames later.
        """
        from bmpuppet.network.nets import best_phase_frame_errors

        config = self.config
        errors = best_phase_frame_errors(scored, phase_candidates(self.steady_cycles[g], scored.shape[1]))
        cost = config.own_cycle_weight * errors.mean()
        late = max(0, SETTLE_LIMIT - config.grace)
        if unsettled and config.settle_weight and late < errors.shape[1]:
            cost = cost + config.settle_weight * self.torch.relu(errors[:, late:] - config.settle_margin).mean()
        return cost

    def _reach_cost(self, g: int, scored):
        """How far the ranges of the reach markers over the scored frames (T, 30) of the gait's
        long free run fall from the data's, raw, once and twice filtered (BodyLimits.reach_cost,
        summed): the fit's MSE weighs a wrist's few centimetres of swing little, and the filter
        pulls extremes inward, so without it a gait plays smaller than its capture."""
        once = self.filt(scored)[0]
        return sum(self.body.reach_cost(frames, g) for frames in (scored, once, self.filt(once)[0]))

    def start_blending(self) -> None:
        """The blend stage: from now on every epoch also runs the blends, with every gait's runs
        at full weight even where they meet the goal, at the learning rate the goal has reached
        (the gaits are fitted with the blends, not disturbed by them after they are fitted)."""
        self.blending = True

    @property
    def checkpoint_net(self) -> Generator:
        """The weights a checkpoint is evaluated and kept with: their moving average over the last
        epochs (average_decay), or the last weights when it is 0. Near the final goal each Adam
        step moves the fit by about as much as the goal's margin, up and down, so the last
        weights rarely meet every check at once; their mean over ~50 epochs does sooner (seed 0
        of the shipped set before the reach terms: epoch 1050 against 2500, docs/results.md)."""
        return self.net if self.averaged is None else self.averaged.module

    @property
    def attracting(self) -> bool:
        """True once runs start from other gaits' states too (the goal is tight enough)."""
        return self.goal <= self.config.attractor_goal

    @property
    def finishing(self) -> bool:
        """True near the final goal, where the full evaluation picks the checkpoint, every switch
        phase pays for a filter that roughens it (switch_smooth_weight), and the worst switch
        runs weigh extra (worst_weight)."""
        return self.attracting and self.goal <= self.config.finish_goal

    def consider(self, mse: Mapping[str, float], worst: Mapping[str, float]) -> None:
        """Keep the weights with the lowest worst-case error among those trained as attractors.

        BPTT through an oscillator can jump across a bifurcation and lose a gait to a fixed
        point, from which it rarely returns; when a gait's error grows collapse_factor times beyond
        the best worst-case error, training goes back to the best weights and optimiser state
        with half the learning rate.
        """
        score = max(max(worst.values()), max(mse.values()))
        if not self.attracting or score < self.best_score:
            self.best_score = score if self.attracting else float("inf")
            self.best_state = snapshot(self.net.state_dict())
            self.best_optimiser = snapshot(self.optimiser.state_dict())
        elif max(mse.values()) > self.config.collapse_factor * max(self.best_score, self.config.goal):
            rate = 0.5 * self.optimiser.param_groups[0]["lr"]
            self.net.load_state_dict(self.best_state)
            self.optimiser.load_state_dict(self.best_optimiser)
            for group in self.optimiser.param_groups:
                group["lr"] = rate
            self.steady_states = self.steady_cycles = None
            if self.averaged is not None:
                self.averaged.n_averaged.zero_()  # the average starts again from the restored weights
            if self.blends is not None:
                self.blends.restart()
            self.rollbacks += 1

    def tighten(self, mse: Mapping[str, float]) -> bool:
        """Tighten the goal when every gait meets it; True once the final goal is met."""
        if max(mse.values()) > self.goal:
            return False
        if self.goal <= self.config.goal:
            return True
        self.goal = max(self.config.goal, self.goal * 0.5)
        rate = self.config.learning_rate
        if self.goal <= self.config.goal:
            rate = self.config.final_learning_rate
        elif self.attracting:
            rate = self.config.attractor_learning_rate
        rate = min(rate, self.optimiser.param_groups[0]["lr"])
        for group in self.optimiser.param_groups:
            group["lr"] = rate
        return False
