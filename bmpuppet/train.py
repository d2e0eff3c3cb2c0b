"""Training the transition filter, then the generator to oscillate every gait as an attractor.

The generator is trained by backpropagation through time, free-running over several cycles,
with the paper's adaptive goal: a gait whose error is above the current goal is trained at full
weight, one that meets it only keeps its place, and once every gait meets the goal the goal
tightens, until it reaches the final goal (0.001 in [-1, 1] units). Each run of a gait starts
either from the rest state, from a hidden state that another gait passes through (every phase
of every other gait's current cycle), from a perturbed state of its own cycle, or where its
long free run got to in the previous epoch (so the cycle it keeps after thousands of frames is
trained too, not only its first cycles), and is scored only after a grace period, against the
target cycle at its best phase. Runs from other states are also scored against the gait's own
long-run cycle, so that a gait has one attractor and not several near the data. No target is
ever given for the frames between gaits: the transitions stay emergent, as in the paper.
"""

from __future__ import annotations

import copy
import hashlib
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bmpuppet.errors import InputError, OverwriteError
from bmpuppet.model import Model, coordinate_range, save_model

if TYPE_CHECKING:
    from bmpuppet.gaitset import GaitSet


FILTER_SEED_OFFSET = 7919  # the filter draws its noise from its own stream, apart from the generator's


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides the result; with the same config and data, the same model."""

    hidden: int = 300
    filter_hidden: int = 150
    goal: float = 0.001
    seed: int = 0
    threads: int = 1
    first_goal: float = 0.02
    grace: int = 24
    scored_frames: int = 60
    learning_rate: float = 1e-3
    attractor_learning_rate: float = 1e-3
    final_learning_rate: float = 5e-5
    attractor_goal: float = 0.01
    phase_samples: int = 12
    noise_starts: int = 2
    steady_runs: bool = True
    own_cycle_weight: float = 1.0
    worst_weight: float = 0.0
    reweigh_switches: bool = False
    start_noise: float = 0.3
    met_weight: float = 0.2
    max_epochs: int = 4500
    max_seconds: float | None = None
    polish_epochs: int = 1500
    check_every: int = 50
    finish_goal: float = 0.00125
    check_frames: int = 10_000
    collapse_factor: float = 10.0
    move_margin: float = 1.25
    move_weight: float = 10.0
    bone_margin: float = 0.03
    bone_weight: float = 15.0
    smooth_ratio: float = 0.95
    smooth_weight: float = 30.0
    filter_noise: float = 0.1
    filter_epochs: int = 6000
    filter_bone_weight: float = 10.0
    context_gain: float = 1.1

    def check(self) -> None:
        """Raise InputError for sizes or rates that cannot train."""
        if self.hidden < 2 or self.filter_hidden < 2:
            raise InputError("hidden sizes must be at least 2")
        if not 0 < self.goal < self.first_goal:
            raise InputError(f"goal must be > 0 and below the first goal {self.first_goal}, got {self.goal}")
        if self.grace < 0 or self.scored_frames < 1:
            raise InputError("grace must be >= 0 and scored frames >= 1")
        if self.threads < 1:
            raise InputError("threads must be at least 1")
        if self.filter_noise < 0 or self.filter_bone_weight < 0:
            raise InputError("filter noise and filter bone weight must be >= 0")


@dataclass
class EpochReport:
    """What one epoch achieved: per-gait mean and worst MSE over its starts, and the goal."""

    epoch: int
    goal: float
    mse: dict[str, float]
    worst: dict[str, float]
    loss: float
    check_score: float | None = None    # evaluation score when checked this epoch (< 1: all pass)


@dataclass
class TrainResult:
    """The best model seen, the loss history and whether training ended early."""

    model: Model
    history: list[EpochReport] = field(default_factory=list)
    reached_goal: bool = False
    targets_met: bool = False           # a checkpoint passed every check of the evaluation
    interrupted: bool = False


def gaitset_digest(names: Sequence[str], cycles: Mapping[str, np.ndarray]) -> str:
    """SHA-256 over gait names and cycle arrays, so a model names the exact data it learned."""
    digest = hashlib.sha256()
    for name in names:
        frames = np.ascontiguousarray(cycles[name], dtype=np.float64)
        digest.update(name.encode())
        digest.update(str(frames.shape).encode())
        digest.update(frames.tobytes())
    return digest.hexdigest()


def load_model_and_gaitset(model_path: str | os.PathLike, data_path: str | os.PathLike) -> tuple[Model, GaitSet]:
    """A model file and the gait-set file it was trained on, refused unless the set holds the
    model's gaits and, where the model records it, the very cycles it learned (SHA-256)."""
    from bmpuppet.gaitset import load_gaitset
    from bmpuppet.model import load_model

    model = load_model(model_path)
    gaitset = load_gaitset(data_path)
    missing = [name for name in model.gait_names if name not in gaitset.cycles]
    if missing:
        raise InputError(f"gait set {data_path} lacks the model's gaits {', '.join(missing)}")
    trained_on = model.metadata.get("gaitset_sha256")
    if trained_on is not None and trained_on != gaitset_digest(model.gait_names, gaitset.cycles):
        raise InputError(f"model {model_path} was trained on other cycles than those in {data_path}; "
                         "pass --data with the gait set it was trained on")
    return model, gaitset


def _seed_everything(seed: int, threads: int):
    import torch

    torch.manual_seed(seed)
    np.random.seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    generator = torch.Generator().manual_seed(seed)
    return generator


def _phase_candidates(cycle, frames: int):
    """(P, frames, 30): the cycle (a (P, 30) array or tensor) started at each of its P phases,
    repeated to `frames` long."""
    length = len(cycle)
    index = (np.arange(length)[:, None] + np.arange(frames)[None, :]) % length
    return cycle[index]


class _BodyLimits:
    """Penalties for frames no body could show: a marker faster than the gait ever moves, or a
    thigh or shank that stretches. They apply to the grace period of every run from another
    state and name no posture, so they add no target for the path between gaits."""

    def __init__(self, cycles_metres: Sequence[np.ndarray], lo: np.ndarray, hi: np.ndarray,
                 config: TrainConfig) -> None:
        import torch

        from bmpuppet.cycles import frame_steps
        from bmpuppet.markers import BONES, INDEX

        self.torch = torch
        self.config = config
        self.lo = torch.as_tensor(lo, dtype=torch.float32)
        self.half_span = torch.as_tensor(0.5 * (hi - lo), dtype=torch.float32)
        self.move_limits = [config.move_margin * float(frame_steps(c).max()) for c in cycles_metres]
        self.bones = [(INDEX[a], INDEX[b]) for a, b in (BONES[n] for n in ("thigh_r", "shank_r", "thigh_l", "shank_l"))]
        self.bone_lengths = [torch.as_tensor(self._lengths(torch.as_tensor(c, dtype=torch.float32)).mean(dim=0))
                             for c in cycles_metres]

    def _lengths(self, markers):
        return self.torch.stack([(markers[..., a, :] - markers[..., b, :]).norm(dim=-1) for a, b in self.bones], dim=-1)

    def _markers(self, frames):
        return (self.lo + (frames + 1.0) * self.half_span).reshape(*frames.shape[:-1], -1, 2)

    def leg_lengths(self, frames):
        """(..., 4) thigh and shank lengths (metres) of frames (..., 30) in [-1, 1] units."""
        return self._lengths(self._markers(frames))

    def penalty(self, raw, filtered, gait: int):
        """raw and twice-filtered frames (B, T, 30) in [-1, 1] units, the first being the frame
        shown before the run.

        Only the grace period counts, where the transition is (later frames are scored against
        the cycle, and limits there would fight the fit). Speed and stretch of the filtered
        frames are summed over frames and markers (one bad frame in a run must count) and
        averaged over runs; the smoothness term asks that the filter lower a run's peak
        frame-to-frame change rather than raise it.
        """
        torch, config = self.torch, self.config
        markers = self._markers(filtered[:, :config.grace + 1])
        raw_markers = self._markers(raw[:, :config.grace + 1])
        stretch = (self._lengths(markers[:, 1:]) / self.bone_lengths[gait] - 1.0).abs()
        stretched = torch.relu(stretch - config.bone_margin).pow(2).sum(dim=(1, 2)).mean()
        moves = (markers[:, 1:] - markers[:, :-1]).norm(dim=-1)
        too_fast = torch.relu(moves - self.move_limits[gait]).pow(2).sum(dim=(1, 2)).mean()
        peak = (markers[:, 1:] - markers[:, :-1]).abs().mean(dim=(2, 3)).amax(dim=1)
        raw_peak = (raw_markers[:, 1:] - raw_markers[:, :-1]).abs().mean(dim=(2, 3)).amax(dim=1)
        rough = torch.relu(peak - config.smooth_ratio * raw_peak).pow(2).mean()
        return config.move_weight * too_fast + config.bone_weight * stretched + config.smooth_weight * rough


class _GeneratorTrainer:
    """One optimiser and the bookkeeping of starts, goal and best checkpoint."""

    def __init__(self, names: Sequence[str], targets: Sequence[np.ndarray], body: _BodyLimits, filt,
                 config: TrainConfig, rng) -> None:
        import torch

        from bmpuppet.nets import Generator

        self.body = body
        self.filt = filt
        self.torch = torch
        self.names = tuple(names)
        self.config = config
        self.rng = rng
        self.lengths = [len(t) for t in targets]
        self.steps = config.grace + config.scored_frames
        self.candidates = [torch.as_tensor(_phase_candidates(t, config.scored_frames), dtype=torch.float32)
                           for t in targets]
        self.from_rest = [torch.as_tensor(_phase_candidates(t, self.steps)[0], dtype=torch.float32)
                          for t in targets]
        self.net = Generator(len(names), config.hidden)
        self.net.initialise(rng, config.context_gain)
        self.optimiser = torch.optim.Adam(self.net.parameters(), lr=config.learning_rate)
        self.cycle_states: list | None = None
        self.steady_states: list | None = None  # where each gait's long free run has got to
        self.steady_cycles: list | None = None  # the last cycle of each long free run (outputs)
        self.goal = config.first_goal
        self.best_score = float("inf")
        self.best_state = copy.deepcopy(self.net.state_dict())
        self.best_optimiser = copy.deepcopy(self.optimiser.state_dict())
        self.rollbacks = 0
        self.switch_weights: dict[tuple[str, str], float] = {}

    def reweigh(self, evaluation) -> None:
        """Double the weight of the runs into a gait from another gait whose switch failed the
        last check (up to 8x), and let it fall back toward 1 once it passes."""
        from bmpuppet.metrics import SETTLE_LIMIT

        for switch in evaluation.switches:
            key = (switch.target, f"from:{switch.source}")
            failed = switch.worst is None or switch.worst > SETTLE_LIMIT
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
        from bmpuppet.nets import best_phase_mse

        torch, config = self.torch, self.config
        groups = self._starts()
        starts = torch.cat([states for parts in groups for _, states in parts])
        sizes = [sum(len(states) for _, states in parts) for parts in groups]
        labels = torch.cat([torch.nn.functional.one_hot(torch.full((n,), g), len(self.names)).float()
                            for g, n in enumerate(sizes)])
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
                frames = torch.cat([shown[offset + 1:offset + n, None], outputs[offset + 1:offset + n]], dim=1)
                total = total + self.body.penalty(frames, self.filt(self.filt(frames)[0])[0], g)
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
                if part == "steady":
                    new_steady_states.append(hidden_states[offset:offset + 1, -1].detach())
                    new_steady_cycles.append(outputs[offset, -self.lengths[g]:].detach())
                elif part != "rest" and config.own_cycle_weight and self.steady_cycles is not None:
                    scored = outputs[offset:offset + n, config.grace:]
                    total = total + config.own_cycle_weight * self._own_cycle_error(g, scored)
                if part != "noise":
                    worst[name] = max(worst[name], float(losses.max().detach()))
                boost = self.switch_weights.get((name, part), 1.0)
                total = total + boost * (1.0 if value > self.goal else config.met_weight) * mean
                offset += n
        self.optimiser.zero_grad()
        total.backward()
        torch.nn.utils.clip_grad_norm_(self.net.parameters(), 1.0)
        self.optimiser.step()
        self.cycle_states = new_cycle_states
        self.steady_states = new_steady_states or None
        self.steady_cycles = new_steady_cycles or None
        return mse, worst, float(total.detach())

    def _own_cycle_error(self, g: int, scored):
        """How far the scored frames of runs from other states lie from the cycle that the gait's
        own long free run follows (MSE at the best phase): one attractor per gait, not several."""
        from bmpuppet.nets import best_phase_frame_errors

        return best_phase_frame_errors(scored, _phase_candidates(self.steady_cycles[g], scored.shape[1])).mean()

    @property
    def attracting(self) -> bool:
        """True once runs start from other gaits' states too (the goal is tight enough)."""
        return self.goal <= self.config.attractor_goal

    @property
    def finishing(self) -> bool:
        """True near the final goal, where the full evaluation picks the checkpoint (and the worst
        switch runs weigh extra, with worst_weight)."""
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
            self.best_state = copy.deepcopy(self.net.state_dict())
            self.best_optimiser = copy.deepcopy(self.optimiser.state_dict())
        elif max(mse.values()) > self.config.collapse_factor * max(self.best_score, self.config.goal):
            rate = 0.5 * self.optimiser.param_groups[0]["lr"]
            self.net.load_state_dict(self.best_state)
            self.optimiser.load_state_dict(self.best_optimiser)
            for group in self.optimiser.param_groups:
                group["lr"] = rate
            self.steady_states = self.steady_cycles = None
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


def _check(net, filt, names: Sequence[str], cycles: Mapping[str, np.ndarray], fps: float,
           lo: np.ndarray, hi: np.ndarray, config: TrainConfig):
    """The evaluation of the current weights (with a shorter stability run)."""
    from bmpuppet.metrics import evaluate
    from bmpuppet.nets import model_from_modules

    model = model_from_modules(net, filt, names, fps, lo, hi)
    return evaluate(model, cycles, stability_frames=config.check_frames, timed=False)


def _train_filter(frames: np.ndarray, config: TrainConfig, rng, body: _BodyLimits):
    """Auto-associate every frame of every gait, optionally from noisy inputs (denoising).

    A denoiser returns a blend of the known postures near its input, and a blend of postures
    has shorter bones than any of them; with filter_bone_weight, an output whose thighs and
    shanks differ in length from those of the frame it reconstructs costs extra.
    """
    import torch

    from bmpuppet.nets import TransitionFilter

    filt = TransitionFilter(config.filter_hidden)
    target = torch.as_tensor(frames, dtype=torch.float32)
    target_lengths = body.leg_lengths(target)
    optimiser = torch.optim.Adam(filt.parameters(), lr=3e-3)
    for _ in range(config.filter_epochs):
        noisy = target + config.filter_noise * torch.randn(target.shape, generator=rng)
        output, loss = filt(noisy, target)
        if config.filter_bone_weight:
            stretch = body.leg_lengths(output) / target_lengths - 1.0
            loss = loss + config.filter_bone_weight * stretch.pow(2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    return filt.requires_grad_(False)


def train(names: Sequence[str], cycles: Mapping[str, np.ndarray], fps: float, config: TrainConfig,
          on_epoch: Callable[[EpochReport], None] | None = None,
          extra_metadata: Mapping[str, object] | None = None) -> TrainResult:
    """Train generator and filter on the named cycles ((frames, 15, 2) metres each).

    Stops when a checkpoint passes every check of the evaluation, `polish_epochs` after every
    gait meets the final goal, at `max_epochs`, at `max_seconds` (which makes the result depend
    on the machine's speed), or on Ctrl-C; in every case the result holds the checkpoint with
    the best evaluation score, or without one the weights with the lowest worst-run error.
    """
    import torch

    from bmpuppet.nets import model_from_modules

    config.check()
    if not names:
        raise InputError("the gait set holds no gaits")
    started = time.monotonic()
    rng = _seed_everything(config.seed, config.threads)
    lo, hi = coordinate_range(cycles[n] for n in names)

    targets = [2.0 * (np.asarray(cycles[n], dtype=np.float64).reshape(len(cycles[n]), -1) - lo) / (hi - lo) - 1.0
               for n in names]
    body = _BodyLimits([cycles[n] for n in names], lo, hi, config)
    filt = _train_filter(np.concatenate(targets), config,
                         torch.Generator().manual_seed(config.seed + FILTER_SEED_OFFSET), body)
    trainer = _GeneratorTrainer(names, targets, body, filt, config, rng)
    result = TrainResult(model=None)  # type: ignore[arg-type]
    polish_left = config.polish_epochs
    epoch = 0
    checked: tuple[float, dict | None, int | None] = (float("inf"), None, None)  # score, weights, epoch
    try:
        while epoch < config.max_epochs and (config.max_seconds is None
                                             or time.monotonic() - started < config.max_seconds):
            mse, worst, loss = trainer.epoch()
            epoch += 1
            report = EpochReport(epoch, trainer.goal, mse, worst, loss)
            result.history.append(report)
            trainer.consider(mse, worst)
            if not result.reached_goal and trainer.tighten(mse):
                result.reached_goal = True
            if trainer.finishing and config.check_every and epoch % config.check_every == 0:
                evaluation = _check(trainer.net, filt, names, cycles, fps, lo, hi, config)
                report.check_score = evaluation.score()
                if config.reweigh_switches:
                    trainer.reweigh(evaluation)
                if report.check_score < checked[0]:
                    checked = (report.check_score, copy.deepcopy(trainer.net.state_dict()), epoch)
            if on_epoch is not None:
                on_epoch(report)
            if checked[0] < 1.0:
                break
            if result.reached_goal:
                if polish_left <= 0:
                    break
                polish_left -= 1
    except KeyboardInterrupt:
        result.interrupted = True
    result.targets_met = checked[0] < 1.0
    trainer.net.load_state_dict(checked[1] if checked[1] is not None else trainer.best_state)
    generator_seconds = time.monotonic() - started
    metadata = {
        "config": asdict(config),
        "epochs": epoch,
        "final_goal_reached": result.reached_goal,
        "interrupted": result.interrupted,
        "best_worst_mse": trainer.best_score,
        "best_check_score": checked[0] if checked[1] is not None else None,
        "best_check_epoch": checked[2],
        "rollbacks": trainer.rollbacks,
        "switch_weights": {f"{t}<-{p}": w for (t, p), w in trainer.switch_weights.items()},
        "seconds": round(generator_seconds, 1),
        "torch_version": torch.__version__,
        "gaitset_sha256": gaitset_digest(names, cycles),
        "filter_noise": config.filter_noise,
        **dict(extra_metadata or {}),
    }
    result.model = model_from_modules(trainer.net, filt, names, fps, lo, hi, metadata)
    return result


def loss_curve_path(model_path: str | os.PathLike) -> Path:
    """Where the loss-curve PNG of a model goes: beside it, `<stem>.loss.png`."""
    path = Path(model_path)
    return path.with_name(f"{path.stem}.loss.png")


def train_file(data_path: str | os.PathLike, model_path: str | os.PathLike, config: TrainConfig, *,
               overwrite: bool, on_epoch: Callable[[EpochReport], None] | None = None) -> TrainResult:
    """Train on a gait-set file and write the model and its loss curve (best model even on Ctrl-C)."""
    from bmpuppet.gaitset import load_gaitset
    from bmpuppet.render.plots import save_loss_curve

    curve = loss_curve_path(model_path)
    for target in (Path(model_path), curve):
        if target.exists() and not overwrite:
            raise OverwriteError(f"{target} exists; pass --force to replace it")
    if not Path(model_path).parent.is_dir():
        raise InputError(f"cannot write {model_path}: folder {Path(model_path).parent} does not exist")
    gaitset = load_gaitset(data_path)
    file_digest = hashlib.sha256(Path(data_path).read_bytes()).hexdigest()
    result = train(gaitset.names, gaitset.cycles, gaitset.fps, config, on_epoch,
                   extra_metadata={"gaitset_file": Path(data_path).name, "gaitset_file_sha256": file_digest})
    save_model(result.model, model_path, overwrite=overwrite)
    if result.history:
        save_loss_curve(curve, [r.epoch for r in result.history],
                        {n: [r.mse[n] for r in result.history] for n in gaitset.names},
                        [r.goal for r in result.history], overwrite=overwrite)
    return result
