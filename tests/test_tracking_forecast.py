"""The tracking forecast and the tempo it sets: its sums against a servo whose answer is known in
closed form, against the motor model with friction and weight on a motion made here, and auto
tempo and check-calibration keeping the predicted p99 under --max-tracking-deg."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from bmpuppet.assets import EXAMPLE_CALIBRATION
from bmpuppet.cli import main
from bmpuppet.control.lead import Lead, choose_lead
from bmpuppet.control.servo_model import follow_goals
from bmpuppet.control.tracking_forecast import WARM_TICKS, TrackingForecast
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import DEG_PER_TICK, load_calibration
from bmpuppet.puppet.joint_loads import joint_loads
from bmpuppet.puppet.servo_figures import servo_figures

CAL = load_calibration(EXAMPLE_CALIBRATION)
FPS = 24.0


def sway(frames: int, period_frames: float, amplitude: np.ndarray, middle: np.ndarray) -> np.ndarray:
    """(frames, 8) joint angles swinging as sines, each joint a quarter period after the last."""
    t = np.arange(frames)[:, None]
    return middle + amplitude * np.sin(2 * np.pi * t / period_frames + np.arange(8) * np.pi / 2)


def test_a_first_order_servo_lags_a_sine_by_the_amount_its_transfer_function_gives():
    """A servo that closes (1 - a) of its gap each tick (shortfall a^(k+1) k ticks after a unit
    step), no friction, no weight: a sine of amplitude A at theta radians a tick, sent L frames
    ahead, leaves an error of A |e^(i w L) (1 - a) / (1 - a e^(-i theta)) - 1|. Tempo 1 and a
    lead of one frame put every goal on a frame, so no interpolation enters."""
    cal = replace(CAL, masses=None)
    lead = Lead(np.full(8, 1 / FPS), "fixed")
    forecast = TrackingForecast(cal, servo_figures(cal), lead, FPS)
    a = 0.6
    forecast.shortfall = np.tile(a ** (np.arange(1, 37)), (8, 1))
    forecast.dead_band_deg = np.zeros(8)
    period, amplitude, tempo = 20.37, 10.0, 1.0         # ticks fall at every phase of the sine, not 20 of them
    angles = sway(4000, period, np.full(8, amplitude), np.zeros(8))
    w = 2 * np.pi / period                             # radians a network frame
    theta, ahead = w * tempo, 1.0 * tempo              # a tick; the lead in frames
    z = np.exp(1j * theta)
    p99_of_sine = np.sin(0.99 * np.pi / 2)             # |sin| of a uniform phase passes it 1% of the time
    expected = p99_of_sine * amplitude * abs(np.exp(1j * w * ahead) * (1 - a) / (1 - a / z) - 1)
    assert forecast.p99(angles, tempo) == pytest.approx(np.full(8, expected), rel=1e-3)


def simulated_p99(cal, lead, angles: np.ndarray, tempo: float) -> np.ndarray:
    """Each joint's p99 on the servo model itself: Coulomb friction, gravity at the pose meant,
    goals rounded to ticks, tracking read as the loop reads it."""
    figures = servo_figures(cal)
    lead_frames = lead.seconds * FPS * tempo
    times = np.arange(int((len(angles) - 1 - lead_frames.max()) / tempo) + 1) * tempo
    frames = np.arange(len(angles))
    meant = np.stack([np.interp(times, frames, angles[:, j]) for j in range(8)], axis=1)
    gravity = joint_loads(meant, cal.segments, cal.masses)[0]
    result = []
    for j, name in enumerate(JOINT_NAMES):
        goal = np.interp(times + lead_frames[j], frames, angles[:, j])
        shaft = follow_goals(cal, name, np.round((goal - goal[0]) / DEG_PER_TICK), FPS, lead.feedforward_1st,
                             figures.params[name], friction=True, gravity=gravity[:, j])
        error = np.abs(np.round(shaft) * DEG_PER_TICK + goal[0] - meant[:, j])[WARM_TICKS:]
        result.append(np.percentile(error, 99))
    return np.array(result)


@pytest.mark.parametrize("lead_ms", [None, 0.0])
def test_the_forecast_is_never_below_the_servo_model_on_a_motion_within_the_speed_limits(lead_ms):
    """Sines of 20-45 degrees at 60-150 deg/s peak (a motion made here, not a shipped gait), with
    the lead auto and off: the forecast is within 10% below (the motor nears full duty at the
    knee with the lead off) and 0.8 deg plus 60% above the simulated p99 of every joint (the
    dead band is added whole)."""
    lead = choose_lead(CAL, lead_ms, "motor", FPS)
    forecast = TrackingForecast(CAL, servo_figures(CAL), lead, FPS)
    amplitude = np.array([20, 35, 25, 20, 20, 45, 25, 20], dtype=float)
    middle = np.array([15, 40, 0, 30, 15, 40, 0, 30], dtype=float)
    angles = sway(400, 36.0, amplitude, middle)
    for tempo in (0.5, 0.9):
        predicted, simulated = forecast.p99(angles, tempo), simulated_p99(CAL, lead, angles, tempo)
        assert np.all(predicted >= 0.9 * simulated), (tempo, predicted, simulated)
        assert np.all(predicted <= 1.6 * simulated + 0.8), (tempo, predicted, simulated)


def steady_p99(path, start_tick: int) -> np.ndarray:
    """Each joint's tracking p99 in a recording from `start_tick` on."""
    records = [json.loads(line) for line in path.read_text().splitlines()]
    rows = [[r["tracking_deg"][name] for name in JOINT_NAMES] for r in records[start_tick:] if r.get("tracking_deg")]
    return np.percentile(np.array(rows), 99, axis=0)


def test_auto_tempo_slows_a_walk_until_its_predicted_tracking_is_within_the_bound(tmp_path, capsys):
    """walk_a on the emulated chain: with the default bound the speed limits set the tempo; with
    --max-tracking-deg 1.5 the forecast sets a lower one, both reasons are printed, and the
    tracking measured after the first two seconds stays within 1.5 degrees on every joint."""
    def run(bound: str) -> tuple[str, np.ndarray]:
        record = tmp_path / f"walk_{bound}.jsonl"
        assert main(["run", "--mock", "--clock", "virtual", "--seconds", "12", "--gait", "walk_a",
                     "--feedback-every", "1", "--max-tracking-deg", bound, "--record", str(record)]) == 0
        line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("  walk_a "))
        return line, steady_p99(record, 48)
    loose, _ = run("10")
    tight, measured = run("1.5")
    loose_tempo, tight_tempo = (float(line.split()[1].rstrip(":")) for line in (loose, tight))
    assert "speed: knee_" in loose and "tracking: predicted p99 at most" in loose
    assert "speed: knee_" in tight and "where its predicted p99 reaches 1.5 deg" in tight
    assert tight_tempo < loose_tempo - 0.1
    assert np.all(measured <= 1.5), measured


def test_check_calibration_prints_both_reasons_and_fails_a_bound_no_tempo_meets(capsys):
    assert main(["check-calibration", str(EXAMPLE_CALIBRATION), "--gaits", "--max-tracking-deg", "1.5"]) == 1
    out = capsys.readouterr().out
    assert out.count("where its predicted p99 reaches 1.5 deg") == 2         # both walks: the forecast sets it
    assert "does not fit: hip_" in out and "stays above --max-tracking-deg 1.5 at any tempo" in out   # the run
    assert main(["check-calibration", str(EXAMPLE_CALIBRATION), "--gaits", "--max-tracking-deg", "0"]) == 2
    assert "--max-tracking-deg must be above 0" in capsys.readouterr().err
