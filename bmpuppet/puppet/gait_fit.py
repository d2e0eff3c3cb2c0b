"""Whether a gait fits a puppet: its joint ranges within the limits, and the tempo its speeds need.

A range outside a joint's limits would be clamped: the puppet cannot make that pose at any
speed. Speed is different: played slower (a tempo below 1 network frame a tick) every joint
turns proportionally slower, so a gait too fast for the servos still plays, at the largest
tempo at which its fastest joint keeps within max_speed_dps. Below MIN_TEMPO a gait is so
slowed down that it no longer reads as the gait.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import Calibration
from bmpuppet.puppet.kinematics import JointRange

MIN_TEMPO = 0.25


@dataclass(frozen=True)
class TempoFit:
    """The largest tempo (at most 1) at which every joint keeps within its speed, and the joint
    that sets it (None when every joint fits at full speed)."""

    tempo: float
    joint: str | None


def range_misfits(cal: Calibration, ranges: Mapping[str, JointRange]) -> list[str]:
    """Where motion with these joint ranges would be clamped by the limits of `cal`."""
    problems = []
    for name in JOINT_NAMES:
        joint, moves = cal.joints[name], ranges[name]
        if moves.low < joint.min_deg:
            problems.append(f"{name} reaches {moves.low:.1f} degrees, below min_deg {joint.min_deg:g}")
        if moves.high > joint.max_deg:
            problems.append(f"{name} reaches {moves.high:.1f} degrees, above max_deg {joint.max_deg:g}")
    return problems


def fit_tempo(limits_dps: Mapping[str, float], peaks_dps: Mapping[str, float]) -> TempoFit:
    """The tempo at which joints turning at `peaks_dps` (at tempo 1) keep within `limits_dps`."""
    tempo, slowest = 1.0, None
    for name, peak in peaks_dps.items():
        if peak > 0 and limits_dps[name] / peak < tempo:
            tempo, slowest = limits_dps[name] / peak, name
    return TempoFit(tempo, slowest)
