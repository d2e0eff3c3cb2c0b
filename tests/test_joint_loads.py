"""The puppet's weight: gravity torque and inertia per joint worked out by hand, the mock chain
sagging under them as torque over stiffness says, and check-calibration naming a heavy limb."""

from __future__ import annotations

import math

import numpy as np
import pytest
from motor_answers import PULSES_PER_RAD, friction_band, stiffness

from bmpuppet.assets import EXAMPLE_CALIBRATION
from bmpuppet.bus.emulated_port import open_emulated_bus
from bmpuppet.cli import main
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import CalibrationError, load_calibration, parse_calibration
from bmpuppet.puppet.joint_loads import G, joint_loads, load_model

CAL = load_calibration(EXAMPLE_CALIBRATION)
TEXT = EXAMPLE_CALIBRATION.read_text()
AT = {name: i for i, name in enumerate(JOINT_NAMES)}


def _pose(**degrees: float) -> np.ndarray:
    return np.array([degrees.get(name, 0.0) for name in JOINT_NAMES])


def test_gravity_torque_and_inertia_of_a_horizontal_leg_by_hand():
    seg, m = CAL.segments, CAL.masses
    torque, inertia = joint_loads(_pose(hip_r=90.0), seg, m)              # thigh and shank straight forward
    thigh_arm, shank_arm = m.thigh.com * seg.thigh, seg.thigh + m.shank.com * seg.shank
    assert torque[AT["hip_r"]] == pytest.approx(-G * (m.thigh.kg * thigh_arm + m.shank.kg * shank_arm))
    assert inertia[AT["hip_r"]] == pytest.approx(m.thigh.kg * thigh_arm ** 2 + m.shank.kg * shank_arm ** 2)
    # the shank hangs forward of the knee: its weight bends the knee (flexion positive)
    assert torque[AT["knee_r"]] == pytest.approx(G * m.shank.kg * m.shank.com * seg.shank)
    assert torque[AT["hip_l"]] == 0.0 and inertia[AT["hip_l"]] > 0                 # the other leg hangs straight


def test_a_forearm_held_forward_pulls_the_elbow_open_and_standing_straight_loads_nothing():
    seg, m = CAL.segments, CAL.masses
    torque, _ = joint_loads(_pose(elbow_l=90.0), seg, m)                 # upper arm down, forearm forward
    assert torque[AT["elbow_l"]] == pytest.approx(-G * m.forearm.kg * m.forearm.com * seg.forearm)
    assert torque[AT["shoulder_l"]] == pytest.approx(-G * m.forearm.kg * m.forearm.com * seg.forearm)
    straight, _ = joint_loads(_pose(), seg, m)
    assert np.abs(straight).max() < 1e-12


def test_the_mock_chain_sags_a_raised_thigh_by_its_torque_over_the_servo_stiffness(clock):
    """Hip at 90 degrees (thigh horizontal): the servo must hold g (m1 r1 + m2 r2), and the
    P controller does so with an error of that torque over its stiffness, within the friction band."""
    hip = CAL.joints["hip_r"]
    bus, chain = open_emulated_bus(CAL.servo_ids, CAL.model, clock=clock, voltage=CAL.supply_voltage,
                                   load=load_model(CAL))
    raised = CAL.ticks_for("hip_r", 90.0)
    chain.servo(hip.servo_id).pose(raised)
    bus.set_torque([hip.servo_id], True)
    clock.sleep(2.0)
    present = bus.read_positions([hip.servo_id])[hip.servo_id]
    torque, _ = joint_loads(_pose(hip_r=90.0), CAL.segments, CAL.masses)
    expected = abs(torque[AT["hip_r"]]) / stiffness(CAL.model, CAL.supply_voltage)
    sag = (raised - present) * hip.direction                          # pulses the thigh has dropped
    assert sag == pytest.approx(expected, abs=friction_band(CAL.model, CAL.supply_voltage) + 1)
    assert expected > 10                                               # 0.134 N m: 15 pulses, 1.3 degrees
    assert math.degrees(sag / PULSES_PER_RAD) < 3
    bus.close()


def test_masses_in_the_calibration_are_checked_with_the_line():
    bad = TEXT.replace("shank:     {grams: 20.0, com: 0.7}", "shank:     {grams: 20.0, com: 1.7}")
    with pytest.raises(CalibrationError, match=r"line \d+: masses shank com is a fraction"):
        parse_calibration(bad, "p.yaml")
    without = TEXT[:TEXT.index("masses:")]
    assert parse_calibration(without).masses is None and load_model(parse_calibration(without)) is None


def test_check_calibration_names_the_joint_and_gait_above_a_fifth_of_stall_torque(tmp_path, capsys):
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(TEXT.replace("upper_arm: {grams: 71.2, com: 0.874}", "upper_arm: {grams: 400.0, com: 1.0}"))
    assert main(["check-calibration", str(heavy), "--gaits"]) == 1
    out = capsys.readouterr().out
    assert "does not fit: shoulder_r needs" in out and "in run, above 1/5 of the xl430-w250's" in out
    assert "lighten or shorten the limb" in out
    assert main(["check-calibration", str(EXAMPLE_CALIBRATION), "--gaits"]) == 0
    out = capsys.readouterr().out
    assert "above 1/5" not in out
