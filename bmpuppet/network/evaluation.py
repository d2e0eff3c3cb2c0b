"""How well a trained oscillator does what the paper claims, measured on the numpy runtime.

Every number comes from the Oscillator that ships (float64 numpy), not from the training
graph. Errors are MSE in the networks' [-1, 1] units; moves, lengths and smoothness in metres.

Definitions (stated once here, printed by `bmpuppet evaluate`):
- fit: from rest, the frames after a GRACE-frame grace period over FIT_CYCLES cycles, against
  the target cycle at its best phase.
- period: the smallest lag whose mean squared self-difference over the last frames of a long
  run is within a hair of the smallest over all lags up to three cycles.
- stability: after STABILITY_FRAMES free-running frames, the last cycle against the target at
  its best phase.
- settled: a switch from gait A to gait B settles at frame s (counted from 0, the first frame
  under B's label) when every frame from s to the end of a run of SETTLE_RUN frames is within
  SETTLE_TOLERANCE (per-frame MSE) of B's steady cycle (the network's own cycle of B, its last
  cycle of the stability run) at the one phase that fits the run's last two cycles best; a run
  whose tail is not on that cycle (another attractor) does not settle. How close the steady
  cycle is to the data is what fit and stability measure.
- smoothness: the mean absolute frame-to-frame difference of the 30 coordinates (metres), per
  frame (the n-th value is frame n against frame n-1, from n = 1), around a switch at frame
  SWITCH_FRAME after a warm-up; its peak is taken over the SETTLE_LIMIT frames from the switch.
- reach: over the last 4 cycles of the stability run, raw, once and twice filtered, the
  fore-aft and vertical range of every ankle, knee, wrist and elbow marker is within
  REACH_TOLERANCE of the data cycle's (or REACH_FLOOR_M, where that is more): the puppet's limbs
  swing as far as the person's (measures.reach).
- body: through every switch (the frame before it to the end of the settle run) the
  twice-filtered thighs and shanks stay within BONE_TOLERANCE of their mean length in the target
  gait, and no marker moves further in one frame than JUMP_FACTOR times the largest one-frame
  move of any marker in the target gait's own cycle (seam included).
- the filter at every switch phase and every blend of two gaits: defined in filter_evaluation.py
  and blend_evaluation.py, whose checks join these.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from bmpuppet.errors import InputError
from bmpuppet.motion.cycles import frame_steps
from bmpuppet.network.blend_evaluation import BLEND_WEIGHTS, BlendEvaluation, evaluate_blends
from bmpuppet.network.filter_evaluation import PhaseFilterEvaluation, evaluate_phases
from bmpuppet.network.measures import (BONE_TOLERANCE, JUMP_FACTOR, REACH_FLOOR_M, REACH_TOLERANCE, bone_lengths,
                                       frame_smoothness, largest_moves, oscillation_period, reach)
from bmpuppet.network.model import Model, load_model_and_gaitset
from bmpuppet.network.oscillator import Oscillator

GRACE = 24
FIT_CYCLES = 3
STABILITY_FRAMES = 10_000
SETTLE_TOLERANCE = 0.005
SETTLE_LIMIT = 48
SETTLE_RUN = 192
SWITCH_FRAME = 21
SMOOTHNESS_FRAMES = 96
TIMED_FRAMES = 5000

# The goals of the "Done when", checked by `passes`.
FIT_GOAL = 0.001
STABILITY_GOAL = 0.002
FILTER_DISTORTION_GOAL = 0.002
FOUNDATION_RANK = 100.0  # see Evaluation.score


def phase_errors(frames: np.ndarray, cycle: np.ndarray) -> np.ndarray:
    """(P,) MSE of frames (N, 30) against the cycle (P, 30) started at each phase."""
    index = (np.arange(len(cycle))[:, None] + np.arange(len(frames))[None, :]) % len(cycle)
    return ((cycle[index] - frames[None]) ** 2).mean(axis=(1, 2))


def best_phase(frames: np.ndarray, cycle: np.ndarray) -> tuple[float, int]:
    """(MSE, phase) of frames against the cycle at the phase that fits best."""
    errors = phase_errors(frames, cycle)
    phase = int(np.argmin(errors))
    return float(errors[phase]), phase


def run_units(osc: Oscillator, frames: int) -> np.ndarray:
    """(frames, 3, 30): raw, once- and twice-filtered outputs of the next frames."""
    return np.array([osc.step_units() for _ in range(frames)])


@dataclass
class GaitReport:
    name: str
    cycle_frames: int
    fit_mse: float
    period: int
    period_error: float
    stability_mse: float
    filter_mse_once: float
    filter_mse_twice: float
    # per output (raw, once, twice filtered) of the steady run: the reach measure of
    # measures.reach (below 1 passes), the range ratio it is at, and which range
    reach_gap: list[float] = field(default_factory=list)
    reach_ratio: list[float] = field(default_factory=list)
    reach_where: list[str] = field(default_factory=list)


@dataclass
class SwitchReport:
    source: str
    target: str
    settle_frames: list[int | None]     # per switch frame of the source cycle; None = never
    worst: int | None
    median: float | None
    bone_error: float                   # largest relative thigh/shank length error, twice filtered
    largest_move: float                 # largest one-frame marker move, twice filtered (metres)
    move_limit: float                   # JUMP_FACTOR x the target cycle's largest move (metres)


@dataclass
class SmoothnessReport:
    source: str
    target: str
    raw: list[float]
    once: list[float]
    twice: list[float]
    raw_peak: float
    twice_peak: float


@dataclass
class Evaluation:
    gaits: list[GaitReport]
    switches: list[SwitchReport]
    smoothness: list[SmoothnessReport]
    step_median_us: float   # one numpy step with two filter passes, this machine, now (not a check)
    blends: BlendEvaluation = field(default_factory=lambda: BlendEvaluation([], []))
    phases: PhaseFilterEvaluation = field(default_factory=lambda: PhaseFilterEvaluation([]))

    def checks(self) -> dict[str, bool]:
        """Each target of the issue's "Done when" that can be measured on a model."""
        limit = SETTLE_LIMIT
        return {
            "fit": all(g.fit_mse <= FIT_GOAL for g in self.gaits),
            "period": all(g.period == g.cycle_frames for g in self.gaits),
            "stability": all(g.stability_mse <= STABILITY_GOAL for g in self.gaits),
            "switches_settle": all(s.worst is not None and s.worst <= limit for s in self.switches),
            "filter_smooths_switch": all(s.twice_peak < s.raw_peak for s in self.smoothness),
            "filter_keeps_gaits": all(max(g.filter_mse_once, g.filter_mse_twice) <= FILTER_DISTORTION_GOAL
                                      for g in self.gaits),
            "gaits_keep_reach": all(max(g.reach_gap) <= 1.0 for g in self.gaits),
            "bones_keep_length": all(s.bone_error <= BONE_TOLERANCE for s in self.switches),
            "no_teleport": all(s.largest_move <= s.move_limit for s in self.switches),
            **self.phases.checks(),
            **self.blends.checks(),
        }

    def foundation_ratio(self) -> float:
        """The largest ratio of a gait or switch measure to its limit (below 1 when the checks
        of gaits, switches and the frame-21 smoothness all pass); a switch that never settles
        from some frames counts 2 plus the share of those frames, a wrong period 10."""
        failed = 10.0
        ratios = [g.fit_mse / FIT_GOAL for g in self.gaits]
        ratios += [g.stability_mse / STABILITY_GOAL for g in self.gaits]
        ratios += [0.0 if g.period == g.cycle_frames else failed for g in self.gaits]
        ratios += [max(g.filter_mse_once, g.filter_mse_twice) / FILTER_DISTORTION_GOAL for g in self.gaits]
        ratios += [max(g.reach_gap) for g in self.gaits]
        ratios += [s.worst / SETTLE_LIMIT if s.worst is not None
                   else 2.0 + sum(f is None for f in s.settle_frames) / len(s.settle_frames)
                   for s in self.switches]
        ratios += [s.bone_error / BONE_TOLERANCE for s in self.switches]
        ratios += [s.largest_move / s.move_limit for s in self.switches]
        ratios += [s.twice_peak / s.raw_peak for s in self.smoothness]
        return float(max(ratios))

    def score(self) -> float:
        """The largest ratio of a measure to its limit: below 1 when every check passes.

        Training keeps the checkpoint with the lowest score, so it is the worst case that
        counts. The gaits and switches come first: while one of their checks fails, the score
        is FOUNDATION_RANK plus their worst ratio, so a checkpoint that keeps every gait and
        switch ranks above any that trades one for better blends or filter phases. Among those
        that keep them, while a blend or every-phase filter check fails, the score is the number
        of those checks that fail plus their worst ratio over FOUNDATION_RANK: more of them
        passing ranks first.
        """
        foundation = self.foundation_ratio()
        if foundation >= 1.0:
            return FOUNDATION_RANK + foundation
        worst = max([foundation, *self.phases.ratios(), *self.blends.ratios()])
        failing = sum(not ok for ok in (*self.phases.checks().values(), *self.blends.checks().values()))
        if failing:
            return float(failing + min(worst, FOUNDATION_RANK) / FOUNDATION_RANK)
        return float(worst)

    def describe(self) -> str:
        """A plain-text report: per gait, per switch, smoothness, then each check."""
        lines = ["gait      frames  fit MSE   period  stability MSE  filter MSE once/twice"]
        for g in self.gaits:
            lines.append(f"{g.name:9} {g.cycle_frames:6d}  {g.fit_mse:.5f}  {g.period:6d}  "
                         f"{g.stability_mse:13.5f}  {g.filter_mse_once:.5f}/{g.filter_mse_twice:.5f}")
        lines.append(f"reach: of the fore-aft (x) and vertical (y) ranges of the ankles, "
                     f"knees, wrists and elbows, the one furthest from the data's (within {REACH_TOLERANCE:.0%} or "
                     f"{100 * REACH_FLOOR_M:g} cm), as a share of it")
        for g in self.gaits:
            lines.append(f"{g.name:9} " + "  ".join(f"{output} {where} {ratio:.2f}" for output, where, ratio
                                                    in zip(("raw", "once", "twice"), g.reach_where, g.reach_ratio)))
        lines.append(f"switch (settled: every later frame within MSE {SETTLE_TOLERANCE} of the target's "
                     "steady cycle)  worst  median  unsettled  bone err  largest move / limit (m)")
        for s in self.switches:
            never = sum(frames is None for frames in s.settle_frames)
            worst = "never" if s.worst is None else str(s.worst)
            median = "-" if s.median is None else f"{s.median:g}"
            lines.append(f"{s.source + ' -> ' + s.target:18} {worst:>6} {median:>7} "
                         f"{never:4d}/{len(s.settle_frames):<3d}"
                         f"  {s.bone_error:8.3f}  {s.largest_move:.3f} / {s.move_limit:.3f}")
        lines.append(f"smoothness peak after a switch at frame {SWITCH_FRAME} (m/frame): raw  twice filtered")
        for s in self.smoothness:
            lines.append(f"{s.source + ' -> ' + s.target:18} {s.raw_peak:.4f}  {s.twice_peak:.4f}")
        lines += self.phases.describe() + self.blends.describe()
        lines.append(f"numpy step with two filter passes: median {self.step_median_us:.1f} us on this machine")
        lines += [f"{'PASS' if ok else 'FAIL'} {name}" for name, ok in self.checks().items()]
        return "\n".join(lines)

    def as_dict(self) -> dict:
        definitions = {
            "grace_frames": GRACE, "fit_cycles": FIT_CYCLES, "stability_frames": STABILITY_FRAMES,
            "settle_tolerance_mse": SETTLE_TOLERANCE, "settle_limit_frames": SETTLE_LIMIT,
            "settle_run_frames": SETTLE_RUN, "switch_frame": SWITCH_FRAME,
            "bone_tolerance": BONE_TOLERANCE, "jump_factor": JUMP_FACTOR,
            "reach_tolerance": REACH_TOLERANCE, "reach_floor_m": REACH_FLOOR_M,
        }
        return {"definitions": definitions, "checks": self.checks(), "score": self.score(),
                "step_median_us": self.step_median_us,
                "gaits": [asdict(g) for g in self.gaits],
                "switches": [asdict(s) for s in self.switches],
                "smoothness": [asdict(s) for s in self.smoothness],
                "filter_every_phase": self.phases.as_dict(), "blends": self.blends.as_dict()}


def _warm_states(osc: Oscillator, gait: str, cycle_frames: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(raw, once- and twice-filtered output (3, 30), hidden state) at each frame of one cycle,
    after a warm-up."""
    osc.reset()
    osc.set_gait(gait)
    osc.state = osc.advance_batch(osc.state, GRACE + FIT_CYCLES * cycle_frames)[0]
    return [(osc.step_units(), osc.state) for _ in range(cycle_frames)]


def _gait_runs(osc: Oscillator, hidden_size: int, lengths: list[int], stability_frames: int
               ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per gait, from rest under its own label: the first GRACE + FIT_CYCLES cycles (frames, raw,
    30: the fit reads no filtered frame) and the last 4 cycles of a stability_frames run (frames,
    raw / once / twice, 30). Every gait runs side by side in one batch: one matrix product a frame
    instead of one a gait, which is most of a checkpoint's evaluation in training."""
    early_frames = GRACE + FIT_CYCLES * max(lengths)
    late_frames = 4 * max(lengths)
    if stability_frames < early_frames + late_frames:
        raise InputError(f"a stability run of {stability_frames} frames is too short for these cycles")
    labels = np.eye(len(lengths))
    start = np.zeros((len(lengths), hidden_size))
    early, hidden = osc.run_batch(start, early_frames, filter_passes=0, labels=labels)
    hidden = osc.advance_batch(hidden, stability_frames - early_frames - late_frames, labels=labels)
    late, _ = osc.run_batch(hidden, late_frames, labels=labels)
    return [(early[:GRACE + FIT_CYCLES * length, g], late[late_frames - 4 * length:, g])
            for g, length in enumerate(lengths)]


def settle_frames(raw: np.ndarray, cycle: np.ndarray) -> int | None:
    """Frame from which raw (N, 30) stays within SETTLE_TOLERANCE of the cycle; None if never."""
    tail = 2 * len(cycle)
    _, phase = best_phase(raw[-tail:], cycle)
    start = (phase - (len(raw) - tail)) % len(cycle)
    index = (start + np.arange(len(raw))) % len(cycle)
    errors = ((raw - cycle[index]) ** 2).mean(axis=1)
    outside = np.nonzero(errors > SETTLE_TOLERANCE)[0]
    if len(outside) and outside[-1] >= len(raw) - tail:
        return None
    return int(outside[-1]) + 1 if len(outside) else 0


def evaluate(model: Model, cycles: Mapping[str, np.ndarray],
             stability_frames: int = STABILITY_FRAMES, timed: bool = True,
             blend_weights: Sequence[float] = BLEND_WEIGHTS) -> Evaluation:
    """Measure fit, period, stability, every switch, the filter at every switch phase and
    every blend of two gaits at `blend_weights` on `cycles` (metres)."""
    evaluation, osc, warm = _foundation(model, cycles, stability_frames)
    evaluation.phases = evaluate_phases(osc, model, warm)
    evaluation.step_median_us = 1e6 * step_median_seconds(model) if timed else float("nan")
    evaluation.blends = evaluate_blends(model, cycles, blend_weights)
    return evaluation


def evaluate_checkpoint(model: Model, cycles: Mapping[str, np.ndarray], stability_frames: int) -> Evaluation:
    """What training asks of a checkpoint (score, foundation_ratio, switches), the numbers of
    `evaluate(..., timed=False)`: while a gait or switch check fails, the score is FOUNDATION_RANK
    plus the foundation ratio whatever the blends and filter phases do, so they are not measured
    then (their reports stay empty), which saves a quarter of the evaluation."""
    evaluation, osc, warm = _foundation(model, cycles, stability_frames)
    if evaluation.foundation_ratio() < 1.0:
        evaluation.phases = evaluate_phases(osc, model, warm)
        evaluation.blends = evaluate_blends(model, cycles)
    return evaluation


def _foundation(model: Model, cycles: Mapping[str, np.ndarray], stability_frames: int
                ) -> tuple[Evaluation, Oscillator, dict[str, list]]:
    """The gaits, switches and smoothness of an evaluation (untimed, no filter phases or
    blends yet), with the oscillator and warm states that the filter phases reuse."""
    names = model.gait_names
    units = {name: model.to_units(cycles[name]) for name in names}
    osc = Oscillator(model)
    gaits, steady = [], {}
    runs = _gait_runs(osc, model.hidden, [len(units[name]) for name in names], stability_frames)
    for name, (early, late) in zip(names, runs):
        cycle = units[name]
        length = len(cycle)
        fit_mse, _ = best_phase(early[GRACE:, 0], cycle)
        period, period_error = oscillation_period(late[:, 0], 3 * length)
        stability_mse, _ = best_phase(late[-length:, 0], cycle)
        steady[name] = late[-length:, 0]
        reaches = [reach(model.to_metres(late[:, output]), cycles[name]) for output in range(3)]
        gaits.append(GaitReport(
            name=name, cycle_frames=length, fit_mse=fit_mse, period=period, period_error=period_error,
            stability_mse=stability_mse,
            filter_mse_once=float(((late[:, 1] - late[:, 0]) ** 2).mean()),
            filter_mse_twice=float(((late[:, 2] - late[:, 0]) ** 2).mean()),
            reach_gap=[gap for gap, _, _ in reaches], reach_ratio=[ratio for _, ratio, _ in reaches],
            reach_where=[where for _, _, where in reaches],
        ))
    warm = {name: _warm_states(osc, name, len(units[name])) for name in names}
    pairs = [(source, target) for source in names for target in names if target != source]
    switches = [_switch_report(model, source, target, warm[source], outputs, steady[target],
                               np.asarray(cycles[target], dtype=np.float64))
                for (source, target), outputs in zip(pairs, _switch_runs(osc, pairs, warm))]
    smoothness = [_smoothness(osc, model, source, target, len(units[source])) for source, target in pairs]
    return Evaluation(gaits, switches, smoothness, step_median_us=float("nan")), osc, warm


def step_median_seconds(model: Model, frames: int = TIMED_FRAMES) -> float:
    """Median wall time of Oscillator.step with two filter passes (a benchmark, not a check)."""
    osc = Oscillator(model, filter_passes=2)
    times = np.empty(frames)
    for i in range(frames):
        started = time.perf_counter()
        osc.step()
        times[i] = time.perf_counter() - started
    return float(np.median(times))


def _switch_runs(osc: Oscillator, pairs: list[tuple[str, str]], warm: dict[str, list]) -> list[np.ndarray]:
    """Per (source, target): SETTLE_RUN frames (frames, runs, raw / once / twice, 30) under the
    target's label from every warm state of the source, every switch in one batch."""
    names = osc.gait_names
    states = np.concatenate([np.array([state for _, state in warm[source]]) for source, _ in pairs])
    labels = np.concatenate([np.tile(np.eye(len(names))[names.index(target)], (len(warm[source]), 1))
                             for source, target in pairs])
    outputs, _ = osc.run_batch(states, SETTLE_RUN, labels=labels)
    bounds = np.cumsum([0] + [len(warm[source]) for source, _ in pairs])
    return [outputs[:, start:end] for start, end in zip(bounds[:-1], bounds[1:])]


def _switch_report(model: Model, source: str, target: str, states: list[tuple[np.ndarray, np.ndarray]],
                   outputs: np.ndarray, cycle: np.ndarray, cycle_metres: np.ndarray) -> SwitchReport:
    reference = bone_lengths(cycle_metres).mean(axis=0)
    shown = np.array([units[2] for units, _ in states])
    settle = [settle_frames(outputs[:, run, 0], cycle) for run in range(len(states))]
    markers = model.to_metres(np.concatenate([shown[None], outputs[:, :, 2]]))
    bone_error = float(np.abs(bone_lengths(markers) / reference - 1.0).max())
    largest_move = float(largest_moves(markers).max())
    settled = [s for s in settle if s is not None]
    complete = len(settled) == len(settle)
    return SwitchReport(
        source=source, target=target, settle_frames=settle,
        worst=max(settled) if complete else None,
        median=float(np.median(settled)) if complete else None,
        bone_error=bone_error, largest_move=largest_move,
        move_limit=JUMP_FACTOR * float(frame_steps(cycle_metres).max()),
    )


def _smoothness(osc: Oscillator, model: Model, source: str, target: str, source_frames: int
                ) -> SmoothnessReport:
    osc.reset()
    osc.set_gait(source)
    run_units(osc, GRACE + FIT_CYCLES * source_frames)
    before = run_units(osc, SWITCH_FRAME)
    osc.set_gait(target)
    after = run_units(osc, SMOOTHNESS_FRAMES - SWITCH_FRAME)
    metres = model.to_metres(np.concatenate([before, after]))
    measure = frame_smoothness(metres)
    window = slice(SWITCH_FRAME - 1, SWITCH_FRAME - 1 + SETTLE_LIMIT)
    return SmoothnessReport(
        source=source, target=target,
        raw=measure[:, 0].tolist(), once=measure[:, 1].tolist(), twice=measure[:, 2].tolist(),
        raw_peak=float(measure[window, 0].max()), twice_peak=float(measure[window, 2].max()),
    )


def evaluate_file(model_path: str | os.PathLike, data_path: str | os.PathLike,
                  blend_weights: Sequence[float] = BLEND_WEIGHTS) -> Evaluation:
    """Evaluate a model file against the gait-set file it was trained on (checked by SHA-256)."""
    model, gaitset = load_model_and_gaitset(model_path, data_path)
    return evaluate(model, gaitset.cycles, blend_weights=blend_weights)
