"""Whether the label space between two gaits holds gaits a body could walk: blends, measured.

The label input takes any convex mixture of gaits, and nothing in the data says what a mixture
should look like; so a blend is judged only by what a body forbids. Definitions (printed by
`bmpuppet evaluate`):
- blend: every pair of gaits (in gait-set order) at the second gait's weight 0.25, 0.5 and
  0.75, run from rest for BLEND_WARMUP frames, then measured over the next BLEND_WINDOW frames.
- period and repeat error: the whole lag that repeats the raw output best (as for a gait) and
  its mean squared self-difference; reported.
- frames a stride: the mean time between the right ankle's forward swings, to a fraction of a
  frame (a period of 89 frames may hold three strides of 29.67); drawn, and checked below.
- settles into a cycle: every raw frame of the window comes back within REPEAT_TOLERANCE
  (mean squared difference, [-1, 1] units) to a frame the blend showed in the RECURRENCE_FRAMES
  before it, at least half the shorter gait's cycle earlier (the recurrence error is the worst
  frame's), and the period is longer than one frame (a blend that comes to a standstill is no
  gait). A cycle whose stride lasts 19.7 frames repeats at no whole lag, yet comes back to the
  curve it has traced; a blend that slips from its stride now and then, or two rhythms that do
  not lock, do not.
- bones: the twice-filtered thighs and shanks against the weighted mean of the two gaits'
  mean lengths, within BONE_TOLERANCE.
- largest move: the largest one-frame move of any twice-filtered marker, at most JUMP_FACTOR
  times the largest one-frame move of the faster gait's cycle (seam included).
- stride: the fore-aft range of an ankle about the pelvis over the last period, the larger of
  the two ankles (metres); reported and drawn, not checked.
- period between: the 0.5 blend of two gaits whose cycles differ in length (by 2 frames or
  more) takes a stride at least a frame shorter than the longer cycle and a frame longer than
  the shorter one (a jog between a walk and a run).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from bmpuppet.errors import InputError
from bmpuppet.markers import INDEX
from bmpuppet.motion.cycles import frame_steps
from bmpuppet.network.measures import (BONE_TOLERANCE, JUMP_FACTOR, bone_lengths, largest_moves,
                                       oscillation_period, recurrence_error)
from bmpuppet.network.model import Model
from bmpuppet.network.oscillator import Oscillator

BLEND_WEIGHTS = (0.25, 0.5, 0.75)
BLEND_WARMUP = 1680
BLEND_WINDOW = 360
REPEAT_TOLERANCE = 1e-4
RECURRENCE_FRAMES = 720  # 30 s at 24 fps


def recurrence_gap(first_cycle: int, second_cycle: int) -> int:
    """How many frames back a blend of two gaits (cycles of these lengths) may first come back
    to a posture: half the shorter cycle, rounded up; nearer frames are neighbours, not returns."""
    return -(-min(first_cycle, second_cycle) // 2)


def blend_weights(step: float) -> list[float]:
    """Every multiple of `step` strictly between 0 and 1 (rounded, so that 0.5 stays 0.5), the
    weights `evaluate --blend-step` measures."""
    if not 0.0 < step <= 0.5:
        raise InputError(f"a blend step must lie in (0, 0.5], got {step:g}")
    return [round(k * step, 9) for k in range(1, int(np.ceil(1.0 / step - 1e-9)))]


def stride(markers: np.ndarray) -> float:
    """Fore-aft range (metres) of the ankles about the pelvis over markers (N, 15, 2), the larger."""
    ankles = markers[:, [INDEX["r_ankle"], INDEX["l_ankle"]], 0] - markers[:, [INDEX["pelvis"]], 0]
    return float(np.ptp(ankles, axis=0).max())


def stride_frames(markers: np.ndarray, period: int) -> float:
    """Frames a stride of markers (N, 15, 2): the mean time between the right ankle's forward
    swings (where its fore-aft place about the pelvis rises through its mean, interpolated
    between frames) over all N, a fraction of a frame where the stride is; `period` without
    two swings."""
    ankle = markers[:, INDEX["r_ankle"], 0] - markers[:, INDEX["pelvis"], 0]
    ankle = ankle - ankle.mean()
    rising = np.nonzero((ankle[:-1] < 0.0) & (ankle[1:] >= 0.0))[0]
    if len(rising) < 2:
        return float(period)
    times = rising + ankle[rising] / (ankle[rising] - ankle[rising + 1])
    return float((times[-1] - times[0]) / (len(times) - 1))


def stride_between(frames: float, low: int, high: int) -> bool:
    """A stride at least a frame longer than the shorter cycle and a frame shorter than the longer."""
    return low + 1 <= frames <= high - 1


def blend_label(first: str, second: str, weight: float) -> str:
    """The schedule syntax of a blend, e.g. walk_a:0.75+run:0.25."""
    return f"{first}:{1.0 - weight:g}+{second}:{weight:g}"


@dataclass
class BlendReport:
    first: str
    second: str
    weight: float               # of the second gait; the first has 1 - weight
    period: int
    repeat_error: float         # mean squared self-difference at the period, raw, [-1, 1] units
    stride_frames: float        # mean frames between the right ankle's forward swings
    recurrence_error: float     # the worst frame's distance (MSE) to the frames before it, raw
    bone_error: float           # largest relative thigh/shank length error, twice filtered
    largest_move: float         # metres, twice filtered
    move_limit: float           # JUMP_FACTOR x the faster gait's largest one-frame move (metres)
    stride: float               # metres

    @property
    def label(self) -> str:
        return blend_label(self.first, self.second, self.weight)

    @property
    def standstill(self) -> bool:
        return self.period == 1

    @property
    def settled(self) -> bool:
        return not self.standstill and self.recurrence_error <= REPEAT_TOLERANCE


@dataclass
class PureGait:
    """A gait's own period and stride on the network (the ends of the blend figure)."""

    name: str
    cycle_frames: int
    period: int
    stride_frames: float
    stride: float
    data_stride: float


@dataclass
class BlendEvaluation:
    blends: list[BlendReport]
    pure: list[PureGait]

    def _cycle_frames(self) -> dict[str, int]:
        return {g.name: g.cycle_frames for g in self.pure}

    def between(self) -> list[tuple[BlendReport, int, int]]:
        """(blend, shorter, longer cycle) of every 0.5 blend of two gaits whose cycle lengths
        leave a whole frame strictly between them."""
        frames = self._cycle_frames()
        pairs = []
        for b in self.blends:
            low, high = sorted((frames[b.first], frames[b.second]))
            if b.weight == 0.5 and high - low >= 2:
                pairs.append((b, low, high))
        return pairs

    def checks(self) -> dict[str, bool]:
        return {
            "blends_settle": all(b.settled for b in self.blends),
            "blend_bones_keep_length": all(b.bone_error <= BONE_TOLERANCE for b in self.blends),
            "blend_no_teleport": all(b.largest_move <= b.move_limit for b in self.blends),
            "blend_period_between": all(stride_between(b.stride_frames, low, high) for b, low, high in self.between()),
        }

    def ratios(self) -> list[float]:
        """Each measure over its limit (below 1 when it passes), for Evaluation.score; a stride
        not between the two gaits' counts 2 plus its distance from the band between them over the
        span of the two cycles, a standstill 2."""
        ratios = [2.0 if b.standstill else b.recurrence_error / REPEAT_TOLERANCE for b in self.blends]
        ratios += [b.bone_error / BONE_TOLERANCE for b in self.blends]
        ratios += [b.largest_move / b.move_limit for b in self.blends]
        ratios += [0.0 if stride_between(b.stride_frames, low, high)
                   else 2.0 + max(low + 1 - b.stride_frames, b.stride_frames - high + 1) / (high - low)
                   for b, low, high in self.between()]
        return ratios

    def series(self) -> list[tuple[str, list[float], list[float], list[float], list[bool]]]:
        """Per pair of gaits: (title, weights of the second gait from 0 to 1, strides, frames a
        stride, settled), the pure gaits at the ends; what the blend figure draws."""
        pure = {g.name: g for g in self.pure}
        pairs: dict[tuple[str, str], list[BlendReport]] = {}
        for b in self.blends:
            pairs.setdefault((b.first, b.second), []).append(b)
        series = []
        for (first, second), blends in pairs.items():
            ends = (pure[first], pure[second])
            series.append((f"{first} to {second}", [0.0, *(b.weight for b in blends), 1.0],
                           [ends[0].stride, *(b.stride for b in blends), ends[1].stride],
                           [ends[0].stride_frames, *(b.stride_frames for b in blends), ends[1].stride_frames],
                           [True, *(b.settled for b in blends), True]))
        return series

    def describe(self) -> list[str]:
        lines = [f"blend from rest, last {BLEND_WINDOW} of {BLEND_WARMUP + BLEND_WINDOW} frames"
                 "            period  frames/stride  repeat MSE  recurs MSE  bone err"
                 "  largest move / limit (m)  stride (m)"]
        for b in self.blends:
            lines.append(f"{b.label:30} {b.period:6d}  {b.stride_frames:13.2f}  {b.repeat_error:10.2e}  "
                         f"{b.recurrence_error:10.2e}  {b.bone_error:8.3f}  "
                         f"{b.largest_move:.3f} / {b.move_limit:.3f}            {b.stride:.3f}")
        lines.append("gaits on the network: " + ", ".join(
            f"{g.name} period {g.period} ({g.stride_frames:.2f} frames a stride) stride {g.stride:.3f} "
            f"(data {g.data_stride:.3f})" for g in self.pure))
        return lines

    def as_dict(self) -> dict:
        weights = sorted({b.weight for b in self.blends})
        definitions = {"weights": weights, "warmup_frames": BLEND_WARMUP,
                       "window_frames": BLEND_WINDOW, "recurrence_frames": RECURRENCE_FRAMES,
                       "repeat_tolerance_mse": REPEAT_TOLERANCE}
        return {"definitions": definitions,
                "blends": [{"label": b.label, **asdict(b)} for b in self.blends],
                "gaits": [asdict(g) for g in self.pure]}


def evaluate_blends(model: Model, cycles: Mapping[str, np.ndarray],
                    weights: Sequence[float] = BLEND_WEIGHTS) -> BlendEvaluation:
    """Run every gait and every blend of two gaits at `weights` (of the second gait) side by side
    from rest and measure each."""
    names = model.gait_names
    rows = [(name, name, 0.0) for name in names]
    rows += [(first, second, weight) for i, first in enumerate(names) for second in names[i + 1:]
             for weight in weights]
    labels = np.zeros((len(rows), len(names)))
    for row, (first, second, weight) in enumerate(rows):
        labels[row, names.index(first)] += 1.0 - weight
        labels[row, names.index(second)] += weight
    osc = Oscillator(model)
    metres = {name: np.asarray(cycles[name], dtype=np.float64) for name in names}
    lengths = {name: bone_lengths(metres[name]).mean(axis=0) for name in names}
    fastest = {name: float(frame_steps(metres[name]).max()) for name in names}
    max_lag = 3 * max(len(metres[name]) for name in names)
    hidden = osc.advance_batch(np.zeros((len(rows), model.hidden)), BLEND_WARMUP - RECURRENCE_FRAMES, labels=labels)
    before, hidden = osc.run_batch(hidden, RECURRENCE_FRAMES, filter_passes=0, labels=labels)
    outputs, _ = osc.run_batch(hidden, BLEND_WINDOW, labels=labels)
    pure, blends = [], []
    for row, (first, second, weight) in enumerate(rows):
        period, repeat_error = oscillation_period(outputs[:, row, 0], max_lag)
        markers = model.to_metres(outputs[:, row, 2])
        gait_stride, frames = stride(markers[-period:]), stride_frames(markers, period)
        if first == second:
            pure.append(PureGait(first, len(metres[first]), period, frames, gait_stride, stride(metres[first])))
            continue
        reference = (1.0 - weight) * lengths[first] + weight * lengths[second]
        gap = recurrence_gap(len(metres[first]), len(metres[second]))
        blends.append(BlendReport(
            first=first, second=second, weight=weight, period=period, repeat_error=repeat_error,
            stride_frames=frames,
            recurrence_error=recurrence_error(outputs[:, row, 0], before[:, row, 0], gap),
            bone_error=float(np.abs(bone_lengths(markers) / reference - 1.0).max()),
            largest_move=float(largest_moves(markers).max()),
            move_limit=JUMP_FACTOR * max(fastest[first], fastest[second]),
            stride=gait_stride,
        ))
    return BlendEvaluation(blends, pure)
