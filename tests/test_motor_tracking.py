"""A mock run on the motor model reports the lag the motor's equations predict for its goals,
and --max-tracking-deg warns where that lag passes it."""

from __future__ import annotations

import math

import pytest
from motor_answers import PULSES_PER_RAD, ramp_lag

from bmpuppet.assets import EXAMPLE_CALIBRATION
from bmpuppet.control.session import BusOptions, RunOptions, run_puppet
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import load_calibration

CAL = load_calibration(EXAMPLE_CALIBRATION)


class NoCommands:
    def poll(self) -> list:
        return []


WALK_TEMPO = 0.77   # what auto tempo plays walk_a at under the speed limits: fixed, so the bound only warns


def _walk(max_tracking_deg: float = 10.0):
    bus = BusOptions(mock=True, clock="virtual", feedback_every=1, max_tracking_deg=max_tracking_deg)
    options = RunOptions(bus=bus, gait="walk_a", seconds=6, lead_ms=0.0, tempo=WALK_TEMPO)  # the motor's own lag
    return run_puppet(options, NoCommands())


@pytest.fixture(scope="module")
def walk():
    return _walk()


def test_every_joint_lags_by_what_the_motor_needs_at_its_speed(walk):
    """At a goal speed v the shaft stays (back-EMF and friction torque at v) / stiffness behind:
    no joint lags more than that at its fastest goal change (plus the sag its weight causes,
    within 2 degrees), and every one that moves lags."""
    stats = walk.tracking.stats
    fastest = walk.goal_speeds.peak
    for i, name in enumerate(JOINT_NAMES):
        speed = fastest[i] / 360 * 4096                                  # pulses/s
        bound = math.degrees(ramp_lag(CAL.model, CAL.supply_voltage, speed) / PULSES_PER_RAD)
        assert 0.5 < stats[name].percentile(99) and stats[name].max < bound + 2.0, (name, bound)
    knee = JOINT_NAMES.index("knee_r")
    assert stats["knee_r"].percentile(99) > 0.5 * math.degrees(
        ramp_lag(CAL.model, CAL.supply_voltage, fastest[knee] / 360 * 4096) / PULSES_PER_RAD)


def _named(summary) -> set[str]:
    """The joints a tracking warning was raised for during the run."""
    return {key.split()[0] for key, history in summary.telemetry.warnings.history.items()
            if "cannot keep up: tracking" in history.text}


def _over(summary, bound: float) -> set[str]:
    return {name for name in JOINT_NAMES if summary.tracking.stats[name].max > bound}


def test_the_tracking_warning_fires_only_where_the_lag_passes_its_bound(walk):
    assert _named(walk) <= _over(walk, 10.0)
    strict = _walk(max_tracking_deg=4.0)
    assert _named(strict) and _named(strict) <= _over(strict, 4.0)
    assert not _named(_walk(max_tracking_deg=30.0))
