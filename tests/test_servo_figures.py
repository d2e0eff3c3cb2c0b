"""The identified figures in use: the motor that meets them (worked from the motor's equations,
tests/motor_answers.py), which joints use them and why not, and the loop closed: `identify --mock`
on a calibration whose identified servos are slower finds those servos again, and `run --mock`,
the lead and auto tempo follow them."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from motor_answers import PULSES_PER_RAD, no_load_speed, stiffness

from bmpuppet.assets import EXAMPLE_CALIBRATION
from bmpuppet.bus.motor_params import identified_params, motor_params
from bmpuppet.cli import main
from bmpuppet.control.lead import choose_lead
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import load_calibration, save_calibration
from bmpuppet.puppet.identified import Figure, Identified, JointFigures
from bmpuppet.puppet.servo_figures import servo_figures

CAL = load_calibration(EXAMPLE_CALIBRATION)
MODEL, VOLTS, FACTORY_P = CAL.model, CAL.supply_voltage, 640


def lag_of(ke: float) -> float:
    """Seconds a ramp lags with back-EMF constant `ke`: (kt ke / R + b) / K, K per radian."""
    p = motor_params(MODEL, VOLTS)
    return (p.kt * ke / p.resistance + p.viscous) / (stiffness(MODEL, VOLTS, FACTORY_P) * PULSES_PER_RAD)


def top_of(ke: float) -> float:
    """Degrees a second at full duty with no load: (kt V / R - coulomb) / (kt ke / R + b)."""
    p = motor_params(MODEL, VOLTS)
    return math.degrees((p.kt * VOLTS / p.resistance - p.coulomb) / (p.kt * ke / p.resistance + p.viscous))


def with_identified(cal, lag_s: float, top_dps: float, joints=JOINT_NAMES, volts: float = VOLTS, failed=None):
    figures = JointFigures(30.0, Figure(lag_s, 0.001), Figure(top_dps, 1.0), Figure(0.0, 0.01))
    return replace(cal, identified=Identified(cal.model, volts, {name: figures for name in joints}, failed or {}))


def test_the_figures_of_the_model_itself_give_back_the_model():
    p = motor_params(MODEL, VOLTS)
    lag, top = lag_of(p.ke), math.degrees(no_load_speed(MODEL, VOLTS))
    assert top_of(p.ke) == pytest.approx(top)
    assert identified_params(MODEL, VOLTS, FACTORY_P, lag, top).ke == pytest.approx(p.ke, rel=1e-9)


@pytest.mark.parametrize("lag_factor, top_factor", [(1.3, 1.0), (1.0, 0.7), (1.2, 0.6), (0.8, 1.1)])
def test_the_identified_motor_is_never_kinder_than_either_figure_and_meets_one(lag_factor, top_factor):
    """A servo measured slower in either figure: the motor lags at least as measured and turns
    no faster than measured, one of the two exactly; measured faster than the model's, still so."""
    p = motor_params(MODEL, VOLTS)
    lag, top = lag_factor * lag_of(p.ke), top_factor * top_of(p.ke)
    ke = identified_params(MODEL, VOLTS, FACTORY_P, lag, top).ke
    assert lag_of(ke) >= lag * (1 - 1e-9) and top_of(ke) <= top * (1 + 1e-9)
    assert min(lag_of(ke) / lag - 1, 1 - top_of(ke) / top) == pytest.approx(0.0, abs=1e-9)


def test_which_joints_use_identified_figures_and_why_a_section_is_not_used():
    assert "the example's (e-Manual and a published fit) for every joint" in servo_figures(CAL).describe()
    lag = lag_of(motor_params(MODEL, VOLTS).ke)
    some = servo_figures(with_identified(CAL, 1.5 * lag, 200.0, ("hip_r", "knee_r"), failed={"elbow_l": "stall"}))
    assert some.identified == ("hip_r", "knee_r")
    assert some.describe() == ("servo figures: identified on the puppet for hip_r, knee_r; the example's (e-Manual "
                               "and a published fit) for shoulder_r, elbow_r, hip_l, knee_l, shoulder_l, elbow_l")
    assert some.top_speed_dps["hip_r"] == pytest.approx(200.0)     # below the 366 / 1.5 its lag alone gives
    assert some.speed_limits(CAL)["hip_r"] == pytest.approx(200.0) and some.speed_limits(CAL)["hip_l"] == 290
    other_supply = servo_figures(with_identified(CAL, lag, 200.0, volts=11.1))
    assert other_supply.identified == ()
    assert "measured at 11.1 V, the calibration's supply is 12 V: run `bmpuppet identify` again" in \
        other_supply.describe()


def test_identify_mock_finds_the_slower_servos_a_calibration_gives_and_run_follows_them(tmp_path, capsys):
    """The example puppet with every servo identified 1.4 times as slow (lag 1.4x, top speed
    1/1.4: one motor, ke raised): identify --mock on it finds those figures within 10%; check-
    calibration and run --mock say the figures are identified, and the lead grows with the lag."""
    p = motor_params(MODEL, VOLTS)
    slow_ke = 1.4 * p.ke + 0.4 * p.viscous * p.resistance / p.kt
    lag, top = lag_of(slow_ke), top_of(slow_ke)
    assert lag == pytest.approx(1.4 * lag_of(p.ke)) and top == pytest.approx(top_of(p.ke) / 1.4)
    slow = tmp_path / "slow.yaml"
    save_calibration(with_identified(CAL, lag, top), slow, overwrite=False)
    found_path = tmp_path / "found.yaml"
    assert main(["identify", "--mock", "--calibration", str(slow), "-o", str(found_path)]) == 0
    found = load_calibration(found_path).identified
    assert set(found.joints) == set(JOINT_NAMES)
    for name, figures in found.joints.items():
        assert figures.time_constant.value == pytest.approx(lag, rel=0.10), name
        assert figures.top_speed.value == pytest.approx(top, rel=0.10), name
    capsys.readouterr()
    assert main(["check-calibration", str(slow), "--gaits"]) == 0
    assert "servo figures: identified on the puppet for every joint" in capsys.readouterr().out
    example, slower = (choose_lead(cal, None, "motor", 24.0) for cal in (CAL, load_calibration(slow)))
    assert all(s > e + 0.005 for s, e in zip(slower.seconds, example.seconds))
    assert main(["run", "--mock", "--clock", "virtual", "--seconds", "4", "--calibration", str(slow),
                 "--gait", "walk_a", "--feedback-every", "1"]) == 0
    out = capsys.readouterr().out
    assert "Servo figures: identified on the puppet for every joint." in out
    line = next(line for line in out.splitlines() if line.startswith("  walk_a "))
    chosen = float(line.split()[1].rstrip(":"))
    assert "speed: knee_" in line and chosen < 0.77 * (top / 290) + 0.02   # the example's 0.77 at 290 deg/s
