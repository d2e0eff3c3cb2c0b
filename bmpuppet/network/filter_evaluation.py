"""Whether the Transition Filter smooths a switch whenever it comes, not only at one frame.

Definitions (printed by `bmpuppet evaluate`):
- phase ratio: a switch from gait A to gait B at one phase of A's cycle (the hidden states of
  the switch checks); over the frame before the switch and PHASE_WINDOW frames after it, the
  peak of the smoothness measure (mean absolute frame-to-frame difference of the 30 outputs, in
  the networks' [-1, 1] units, as the paper plots it: every coordinate counts by its own range)
  of the twice-filtered output over that of the raw output. Below 1: the filter smoothed it.
- steady ratio: the same ratio on B's own cycle, from each of its phases under B's label: what
  the filter does to the gait itself, with no switch.
- targets: per switch, the median phase ratio below 1 and at most the target's steady ratio
  (the filter smooths a switch at least as much as the gait it ends in), and no phase above
  WORST_RATIO.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from bmpuppet.network.measures import frame_smoothness
from bmpuppet.network.model import Model
from bmpuppet.network.oscillator import Oscillator

PHASE_WINDOW = 12
WORST_RATIO = 1.1

# (raw, once- and twice-filtered output (3, 30), hidden state) at each phase of a gait's cycle
WarmStates = list[tuple[np.ndarray, np.ndarray]]


@dataclass
class PhaseFilterReport:
    source: str
    target: str
    ratios: list[float]         # per switch phase of the source cycle
    below_share: float          # share of phases whose ratio is below 1
    median: float
    worst: float
    steady_ratio: float         # median over the target's own phases, no switch


@dataclass
class PhaseFilterEvaluation:
    switches: list[PhaseFilterReport]

    def checks(self) -> dict[str, bool]:
        return {
            "filter_every_phase_median": all(s.median < 1.0 and s.median <= s.steady_ratio
                                             for s in self.switches),
            "filter_every_phase_worst": all(s.worst <= WORST_RATIO for s in self.switches),
        }

    def ratios(self) -> list[float]:
        """Each measure over its limit (below 1 when it passes), for Evaluation.score."""
        ratios = [s.median for s in self.switches]
        ratios += [s.median / s.steady_ratio for s in self.switches]
        ratios += [s.worst / WORST_RATIO for s in self.switches]
        return ratios

    def describe(self) -> list[str]:
        lines = [f"filter at every switch phase, peak over {PHASE_WINDOW} frames, twice filtered / raw:"
                 "  below 1  median  worst  target's steady ratio"]
        for s in self.switches:
            lines.append(f"{s.source + ' -> ' + s.target:18} {s.below_share:7.0%}  {s.median:6.3f}  "
                         f"{s.worst:5.3f}  {s.steady_ratio:.3f}")
        return lines

    def as_dict(self) -> dict:
        return {"definitions": {"window_frames": PHASE_WINDOW, "worst_ratio": WORST_RATIO},
                "switches": [asdict(s) for s in self.switches]}


def phase_ratios(osc: Oscillator, states: WarmStates, target: str) -> np.ndarray:
    """(P,) twice-filtered over raw smoothness peak of a run under `target`'s label from each
    of the warm states, the frame shown before the switch included."""
    shown = np.array([units for units, _ in states])
    osc.set_gait(target)
    outputs, _ = osc.run_batch(np.array([state for _, state in states]), PHASE_WINDOW)
    frames = np.concatenate([shown[None], outputs])
    peaks = frame_smoothness(frames.reshape(*frames.shape[:-1], -1, 2)).max(axis=0)
    return peaks[:, 2] / peaks[:, 0]


def evaluate_phases(osc: Oscillator, model: Model, warm: dict[str, WarmStates]) -> PhaseFilterEvaluation:
    """Every ordered switch from every phase, beside each target's steady ratio."""
    names = model.gait_names
    steady = {name: float(np.median(phase_ratios(osc, warm[name], name))) for name in names}
    switches = []
    for source in names:
        for target in names:
            if target == source:
                continue
            ratios = phase_ratios(osc, warm[source], target)
            switches.append(PhaseFilterReport(
                source=source, target=target, ratios=ratios.tolist(),
                below_share=float((ratios < 1.0).mean()), median=float(np.median(ratios)),
                worst=float(ratios.max()), steady_ratio=steady[target]))
    return PhaseFilterEvaluation(switches)
