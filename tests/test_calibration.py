"""Calibration files: every validation message names joint and line; saving; angles to ticks."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from bmpuppet.assets import EXAMPLE_CALIBRATION
from bmpuppet.puppet.calibration import (CalibrationError, TickMapper, load_calibration,
                                  parse_calibration, save_calibration)
from bmpuppet.errors import InputError, OverwriteError
from bmpuppet.markers import JOINT_NAMES

GOOD = """\
bus:
  port: /dev/ttyUSB0
  baud: 1000000
  protocol: 2.0
model: xl430-w250
joints:
  hip_r:
    id: 1
    zero_ticks: 2048
    direction: 1
    min_deg: -40
    max_deg: 60
    max_speed_dps: 240
  knee_r: {id: 2, zero_ticks: 1000, direction: -1, min_deg: -5, max_deg: 80, max_speed_dps: 300}
  shoulder_r: {id: 3, zero_ticks: 2048, direction: 1, min_deg: -50, max_deg: 50, max_speed_dps: 240}
  elbow_r: {id: 4, zero_ticks: 2048, direction: 1, min_deg: 0, max_deg: 120, max_speed_dps: 240}
  hip_l: {id: 5, zero_ticks: 2048, direction: -1, min_deg: -40, max_deg: 60, max_speed_dps: 240}
  knee_l: {id: 6, zero_ticks: 3000, direction: 1, min_deg: -5, max_deg: 80, max_speed_dps: 300}
  shoulder_l: {id: 7, zero_ticks: 2048, direction: -1, min_deg: -50, max_deg: 50, max_speed_dps: 240}
  elbow_l: {id: 8, zero_ticks: 2048, direction: -1, min_deg: 0, max_deg: 120, max_speed_dps: 240}
rest_pose: {hip_r: 0, knee_r: 5, shoulder_r: 0, elbow_r: 10, hip_l: 0, knee_l: 5, shoulder_l: 0, elbow_l: 10}
segments:
  trunk: 0.2
  head: 0.08
  shoulder_drop: 0.03
  thigh: 0.14
  shank: 0.14
  upper_arm: 0.1
  forearm: 0.1
"""


def line_of(text: str, fragment: str) -> int:
    """1-based number of the (only) line holding `fragment`."""
    hits = [i + 1 for i, line in enumerate(text.splitlines()) if fragment in line]
    assert len(hits) == 1, (fragment, hits)
    return hits[0]


def expect_error(text: str, line: int, joint: str | None, message: str) -> None:
    with pytest.raises(CalibrationError) as caught:
        parse_calibration(text, "puppet.yaml")
    text_of_error = str(caught.value)
    assert text_of_error.startswith(f"puppet.yaml line {line}: "), text_of_error
    if joint is not None:
        assert f"joint {joint}: " in text_of_error, text_of_error
    assert re.search(message, text_of_error), text_of_error


def test_good_text_parses_into_the_contract():
    cal = parse_calibration(GOOD)
    assert (cal.port, cal.baud, cal.protocol, cal.model) == ("/dev/ttyUSB0", 1_000_000, 2.0, "xl430-w250")
    assert tuple(cal.joints) == JOINT_NAMES
    assert cal.servo_ids == (1, 2, 3, 4, 5, 6, 7, 8)
    assert cal.joints["knee_r"].direction == -1 and cal.joints["knee_r"].max_deg == 80.0
    assert cal.rest_pose["elbow_l"] == 10.0 and cal.segments.thigh == 0.14


def test_unknown_joint():
    text = GOOD.replace("  hip_l: {id: 5", "  hip_x: {id: 5")
    expect_error(text, line_of(text, "hip_x"), "hip_x", "unknown joint in joints")


def test_missing_joint():
    text = "\n".join(line for line in GOOD.splitlines() if not line.startswith("  elbow_l:")) + "\n"
    expect_error(text, line_of(text, "joints:"), "elbow_l", "missing from joints")
    text = GOOD.replace("  forearm: 0.1\n", "")
    expect_error(text, line_of(text, "segments:"), None, "missing field forearm in segments")


def test_duplicate_id():
    text = GOOD.replace("knee_l: {id: 6", "knee_l: {id: 2")
    expect_error(text, line_of(text, "knee_l: {id: 2"), "knee_l",
                 rf"duplicate servo ID 2, already used by knee_r \(line {line_of(text, 'knee_r: {id: 2')}\)")


def test_min_not_below_max():
    text = GOOD.replace("min_deg: -50, max_deg: 50, max_speed_dps: 240}\n  elbow_r",
                        "min_deg: 50, max_deg: 50, max_speed_dps: 240}\n  elbow_r")
    expect_error(text, line_of(text, "shoulder_r: {"), "shoulder_r", "min_deg 50 is not below max_deg 50")


def test_zero_outside_the_limits():
    text = GOOD.replace("elbow_r: {id: 4, zero_ticks: 2048, direction: 1, min_deg: 0",
                        "elbow_r: {id: 4, zero_ticks: 2048, direction: 1, min_deg: 10")
    expect_error(text, line_of(text, "elbow_r: {"), "elbow_r", r"zero degrees .* outside the limits 10\.\.120")


def test_zero_ticks_outside_the_model_range():
    text = GOOD.replace("    zero_ticks: 2048\n", "    zero_ticks: 4096\n", 1)
    expect_error(text, line_of(text, "zero_ticks: 4096"), "hip_r",
                 r"zero_ticks 4096 is outside the xl430-w250 range 0\.\.4095")


def test_limit_ticks_outside_the_model_range():
    """knee_l sits at tick 3000; 80 degrees on is 3910 (inside) but 100 degrees is 4138."""
    text = GOOD.replace("knee_l: {id: 6, zero_ticks: 3000, direction: 1, min_deg: -5, max_deg: 80",
                        "knee_l: {id: 6, zero_ticks: 3000, direction: 1, min_deg: -5, max_deg: 100")
    expect_error(text, line_of(text, "knee_l: {"), "knee_l", r"max_deg 100 is tick 4138, outside .* 0\.\.4095")


def test_missing_field():
    text = GOOD.replace("    max_speed_dps: 240\n", "", 1)
    expect_error(text, line_of(text, "  hip_r:"), "hip_r", "missing field max_speed_dps")


def test_unknown_field():
    text = GOOD.replace("    max_speed_dps: 240\n", "    max_speed_dps: 240\n    speed: 3\n", 1)
    expect_error(text, line_of(text, "speed: 3"), "hip_r", "unknown field speed")


@pytest.mark.parametrize("old, new, field, shown", [
    ("    id: 1\n", "    id: one\n", "id", "an integer, got 'one'"),
    ("    id: 1\n", "    id: 1.5\n", "id", "an integer, got 1.5"),
    ("    direction: 1\n", "    direction: true\n", "direction", "an integer, got True"),
    ("    min_deg: -40\n", "    min_deg: [1, 2]\n", "min_deg", "a number, got a list or mapping"),
    ("    max_deg: 60\n", "    max_deg: .nan\n", "max_deg", "a number, got nan"),
])
def test_wrong_type(old, new, field, shown):
    text = GOOD.replace(old, new, 1)
    expect_error(text, line_of(text, new.strip()), "hip_r", f"{field} must be {re.escape(shown)}")


def test_direction_must_be_a_sign():
    text = GOOD.replace("    direction: 1\n", "    direction: 2\n", 1)
    expect_error(text, line_of(text, "direction: 2"), "hip_r", "direction must be 1 or -1")


def test_rest_pose_outside_the_limits():
    text = GOOD.replace("knee_l: 5,", "knee_l: 95,")
    expect_error(text, line_of(text, "rest_pose:"), "knee_l", r"rest_pose 95 is outside the limits -5\.\.80")


def test_bus_and_model_errors_name_the_line():
    text = GOOD.replace("baud: 1000000", "baud: 1000")
    expect_error(text, 3, None, "bus baud 1000 is not a baud rate the xl430-w250 can be set to")
    text = GOOD.replace("baud: 1000000", "baud: 4500000").replace("model: xl430-w250", "model: xl330-m288")
    expect_error(text, 3, None, r"xl330-m288 can be set to \(9600, .*, 4000000\)")
    parse_calibration(text.replace("baud: 4500000", "baud: 4000000"))
    text = GOOD.replace("protocol: 2.0", "protocol: 1.0")
    expect_error(text, 4, None, "only 2.0")
    text = GOOD.replace("model: xl430-w250", "model: ax12")
    expect_error(text, 5, None, r"servo model 'ax12' is not supported \(xl430-w250")
    text = GOOD.replace("  thigh: 0.14", "  thigh: 0")
    expect_error(text, line_of(text, "thigh: 0"), None, "segments thigh must be above 0 metres")


def test_repeated_key_and_broken_yaml():
    text = GOOD.replace("  knee_r: {id: 2", "  hip_r: {id: 2")
    expect_error(text, line_of(text, "hip_r: {id: 2"), None, r"hip_r appears twice \(first on line 7\)")
    text = GOOD.replace("  hip_r:\n", "  hip_r:\n   - [\n", 1)
    with pytest.raises(CalibrationError, match=r"^puppet.yaml line \d+: not valid YAML"):
        parse_calibration(text, "puppet.yaml")
    with pytest.raises(CalibrationError, match="empty"):
        parse_calibration("# nothing\n", "puppet.yaml")


def test_yaml_tags_that_build_objects_are_refused():
    text = GOOD.replace("port: /dev/ttyUSB0", "port: !!python/object/apply:os.system ['true']")
    with pytest.raises(CalibrationError, match="line 2"):
        parse_calibration(text, "puppet.yaml")


def test_missing_file(tmp_path):
    with pytest.raises(CalibrationError, match="does not exist"):
        load_calibration(tmp_path / "nope.yaml")


def test_example_puppet_loads_and_the_asset_is_a_symlink():
    cal = load_calibration(EXAMPLE_CALIBRATION)
    assert cal.model == "xl430-w250" and cal.baud == 1_000_000
    assert cal.servo_ids == tuple(range(1, 9))
    assert os.path.islink(EXAMPLE_CALIBRATION)
    assert os.readlink(EXAMPLE_CALIBRATION) == "../../calibration/example_puppet.yaml"


def test_save_round_trips_and_never_overwrites_unasked(tmp_path):
    cal = parse_calibration(GOOD)
    target = tmp_path / "mine.yaml"
    save_calibration(cal, target, overwrite=False)
    assert load_calibration(target) == cal
    before = target.read_bytes()
    with pytest.raises(OverwriteError, match="--force"):
        save_calibration(cal, target, overwrite=False)
    assert target.read_bytes() == before
    save_calibration(cal, target, overwrite=True)
    assert [p.name for p in tmp_path.iterdir()] == ["mine.yaml"]


def test_ticks_follow_offset_and_direction():
    cal = parse_calibration(GOOD)
    assert cal.ticks_for("hip_r", 0) == 2048
    assert cal.ticks_for("hip_r", 90) == 2048 + 1024
    assert cal.ticks_for("knee_r", 90) == 1000 - 1024
    assert cal.degrees_for("knee_r", 1000 - 512) == pytest.approx(45.0)
    low, high = cal.position_limits()
    assert low[2] == cal.ticks_for("knee_r", 80) and high[2] == cal.ticks_for("knee_r", -5)


def test_tick_mapper_clamps_and_counts():
    cal = parse_calibration(GOOD)
    mapper = TickMapper(cal, fps=24)
    angles = np.zeros(8)
    angles[JOINT_NAMES.index("knee_r")] = 100.0                 # above max 80
    angles[JOINT_NAMES.index("elbow_l")] = -30.0                # below min 0
    goals = mapper(angles)
    assert goals[2] == cal.ticks_for("knee_r", 80) and goals[8] == cal.ticks_for("elbow_l", 0)
    assert goals[1] == 2048
    assert mapper.last_clamped == ("knee_r", "elbow_l") and mapper.last_clamps == 2
    mapper(np.zeros(8))
    assert mapper.clamps == 2 and mapper.last_clamps == 0


def test_tick_mapper_caps_speed_from_the_present_position():
    """hip_r may move 240 deg/s = 10 degrees a tick at 24 fps; it walks to 35 in four ticks."""
    cal = parse_calibration(GOOD)
    mapper = TickMapper(cal, fps=24)
    mapper.reset({servo: cal.ticks_for(name, 0) for name, servo in zip(JOINT_NAMES, cal.servo_ids)})
    target = np.zeros(8)
    target[0] = 35.0
    hip = [mapper(target)[1] for _ in range(5)]
    assert hip == [cal.ticks_for("hip_r", d) for d in (10, 20, 30, 35, 35)]
    assert mapper.caps == 3 and mapper.last_caps == 0


def test_tick_mapper_start_is_clamped_into_the_limits():
    """A servo found beyond its limit is commanded inside them, never further out."""
    cal = parse_calibration(GOOD)
    mapper = TickMapper(cal, fps=24)
    present = {servo: cal.ticks_for(name, 0) for name, servo in zip(JOINT_NAMES, cal.servo_ids)}
    present[1] = cal.ticks_for("hip_r", 70)                     # max is 60
    mapper.reset(present)
    assert mapper(np.full(8, 0.0))[1] == cal.ticks_for("hip_r", 50)


def test_tick_mapper_refuses_bad_input():
    mapper = TickMapper(parse_calibration(GOOD))
    with pytest.raises(InputError, match="8 finite degrees"):
        mapper(np.array([np.nan] * 8))
    with pytest.raises(InputError, match=r"lack servo IDs \[8\]"):
        mapper.reset({i: 2048 for i in range(1, 8)})


def test_default_gaits_fit_inside_the_example_puppet_at_their_tempo():
    """Two laps of every default gait cycle, played at the tempo check-calibration gives it, pass the
    example puppet's limits and speed caps untouched; at tempo 1 the faster gaits would be capped."""
    from bmpuppet.assets import DEFAULT_GAITSET
    from bmpuppet.motion.gaitset import load_gaitset
    from bmpuppet.puppet.gait_fit import fit_tempo
    from bmpuppet.puppet.servo_figures import servo_figures
    from bmpuppet.puppet.kinematics import cycle_ranges, joint_angles
    cal = load_calibration(EXAMPLE_CALIBRATION)
    gaitset = load_gaitset(DEFAULT_GAITSET)
    for name, cycle in gaitset.cycles.items():
        peaks = {joint: r.top_speed_dps for joint, r in cycle_ranges(cycle, gaitset.fps).items()}
        tempo = fit_tempo(servo_figures(cal).speed_limits(cal), peaks).tempo
        angles = joint_angles(np.concatenate([cycle, cycle, cycle[:1]]))
        for played_at, expect_caps in ((0.999 * tempo, False), (1.0, tempo < 1.0)):
            frames = np.arange(0.0, len(angles) - 1, played_at)
            played = np.stack([np.interp(frames, np.arange(len(angles)), angles[:, i]) for i in range(8)], axis=1)
            mapper = TickMapper(cal, fps=gaitset.fps)
            mapper.reset({servo: cal.ticks_for(joint, played[0, i])
                          for i, (joint, servo) in enumerate(zip(JOINT_NAMES, cal.servo_ids))})
            for frame in played:
                mapper(frame)
            assert mapper.clamps == 0 and (mapper.caps > 0) == expect_caps, (name, played_at)


def test_cli_checks_a_calibration_in_one_line(tmp_path, capsys):
    from bmpuppet.cli import main
    assert main(["check-calibration", str(EXAMPLE_CALIBRATION)]) == 0
    assert "ok: 8 x xl430-w250" in capsys.readouterr().out
    broken = tmp_path / "broken.yaml"
    broken.write_text(GOOD.replace("knee_l: {id: 6", "knee_l: {id: 2"))
    assert main(["check-calibration", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"line {line_of(GOOD, 'knee_l: {id: 6')}: joint knee_l: duplicate servo ID 2" in err


def test_cli_draws_the_puppet_png_and_keeps_an_existing_file(tmp_path, capsys):
    from bmpuppet.cli import main
    target = tmp_path / "puppet.png"
    assert main(["draw-puppet", "-o", str(target)]) == 0
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    size = target.stat().st_size
    assert main(["draw-puppet", "-o", str(target)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err and target.stat().st_size == size


def test_misfits_name_the_joint_and_what_would_be_clamped(tmp_path, capsys):
    from bmpuppet.cli import main
    from bmpuppet.puppet.gait_fit import TempoFit, fit_tempo, range_misfits
    from bmpuppet.puppet.servo_figures import servo_figures
    from bmpuppet.puppet.kinematics import JointRange
    cal = parse_calibration(GOOD)
    ranges = {name: JointRange(0.0, 1.0, 10.0) for name in JOINT_NAMES}
    assert range_misfits(cal, ranges) == []
    ranges["knee_r"] = JointRange(-7.0, 95.0, 500.0)
    assert range_misfits(cal, ranges) == ["knee_r reaches -7.0 degrees, below min_deg -5",
                                          "knee_r reaches 95.0 degrees, above max_deg 80"]
    limits = servo_figures(cal).speed_limits(cal)
    fit = fit_tempo(limits, {name: r.top_speed_dps for name, r in ranges.items()})
    assert (fit.tempo, fit.joint) == (pytest.approx(300 / 500), "knee_r")
    assert fit_tempo(limits, {name: 10.0 for name in JOINT_NAMES}) == TempoFit(1.0, None)
    tight = tmp_path / "tight.yaml"
    tight.write_text(GOOD)                     # max_deg 60 at the hips: the run (90) does not fit
    assert main(["check-calibration", str(tight), "--gaits"]) == 1
    out = capsys.readouterr().out
    assert "does not fit: hip_r reaches 89" in out and "some gaits would be clamped" in out
    assert main(["check-calibration", str(EXAMPLE_CALIBRATION), "--gaits"]) == 0
    out = capsys.readouterr().out
    assert "every gait fits" in out and out.count("fits the speed limits at tempo") == 3
    slow = tmp_path / "slow.yaml"                # 40 deg/s at the knees: the run would need tempo < 0.25
    slow.write_text(GOOD.replace("max_deg: 60", "max_deg: 100").replace("max_speed_dps: 300", "max_speed_dps: 40"))
    assert main(["check-calibration", str(slow), "--gaits"]) == 1
    assert "does not fit: knee_" in capsys.readouterr().out


def test_supply_voltage_defaults_to_the_models_recommended_one_and_is_saved():
    cal = parse_calibration(GOOD)
    assert cal.supply_voltage == 11.1                       # XL430-W250: recommended 11.1 V (e-Manual)
    text = GOOD.replace("model: xl430-w250\n", "model: xl430-w250\nsupply_voltage: 12\n")
    assert parse_calibration(text).supply_voltage == 12.0
    from bmpuppet.puppet.calibration import calibration_text
    assert parse_calibration(calibration_text(parse_calibration(text))).supply_voltage == 12.0


@pytest.mark.parametrize("value, message", [
    ("14.8", "supply voltage 14.8 V is outside the xl430-w250 input range 6.5 ~ 12 V"),
    ("twelve", "supply_voltage must be a number, got 'twelve'"),
])
def test_a_supply_voltage_the_model_cannot_take_names_the_line(value, message):
    text = GOOD.replace("model: xl430-w250\n", f"model: xl430-w250\nsupply_voltage: {value}\n")
    expect_error(text, line_of(text, "supply_voltage"), None, message)


def test_a_joint_faster_than_its_servo_at_the_supply_voltage_names_joint_and_line():
    text = GOOD.replace("max_deg: 80, max_speed_dps: 300}\n  shoulder_r",
                        "max_deg: 80, max_speed_dps: 350}\n  shoulder_r")
    expect_error(text, line_of(text, "knee_r: {id: 2"), "knee_r", re.escape(
                 "max_speed_dps 350 is above what a xl430-w250 turns at 11.1 V (342 deg/s with no load, e-Manual; "
                 "about 274 under load): lower it, or raise supply_voltage"))
    at_12_volts = text.replace("model: xl430-w250\n", "model: xl430-w250\nsupply_voltage: 12.0\n")
    assert parse_calibration(at_12_volts).joints["knee_r"].max_speed_dps == 350      # 366 deg/s at 12 V
    too_fast = at_12_volts.replace("max_speed_dps: 350}", "max_speed_dps: 370}")
    expect_error(too_fast, line_of(too_fast, "knee_r: {id: 2"), "knee_r",
                 re.escape("above what a xl430-w250 turns at 12 V (366 deg/s"))


IDENTIFIED = """\
identified:
  model: xl430-w250
  supply_voltage: 12.0
  joints:
    hip_r: {pose_deg: 45, time_constant_s: 0.038, time_constant_error_s: 0.001, top_speed_dps: 358,
            top_speed_error_dps: 2, sag_deg: -0.93, sag_error_deg: 0.02}
  failed:
    knee_r: did not move in the ramp at 30 deg/s
"""


def test_the_identified_section_is_read_typed_and_round_trips(tmp_path):
    cal = parse_calibration(GOOD + IDENTIFIED)
    assert parse_calibration(GOOD).identified is None
    identified = cal.identified
    assert (identified.model, identified.supply_voltage) == ("xl430-w250", 12.0)
    hip = identified.joint("hip_r")
    assert (hip.pose_deg, hip.time_constant.value, hip.time_constant.error) == (45.0, 0.038, 0.001)
    assert (hip.top_speed.value, hip.sag.value, hip.sag.error) == (358.0, -0.93, 0.02)
    assert identified.joint("knee_r") is None
    assert identified.failed == {"knee_r": "did not move in the ramp at 30 deg/s"}
    save_calibration(cal, tmp_path / "mine.yaml", overwrite=False)
    assert load_calibration(tmp_path / "mine.yaml") == cal


@pytest.mark.parametrize("old, new, joint, message", [
    ("time_constant_s: 0.038", "time_constant_s: 0", "hip_r", "time_constant_s must be above 0, got 0"),
    ("sag_error_deg: 0.02", "sag_error_deg: -0.02", "hip_r", "sag_error_deg is a fit error: 0 or more"),
    ("sag_error_deg: 0.02", "sag_err: 0.02", "hip_r", "unknown field sag_err in identified joint"),
    ("    hip_r: {pose", "    hip_x: {pose", "hip_x", "unknown joint in identified joints"),
    ("    knee_r: did", "    hip_r: did", "hip_r", "both fitted .identified joints. and failed"),
    ("  supply_voltage: 12.0", "  supply_voltage: 13", None, "supply voltage 13 V is outside"),
])
def test_a_bad_identified_section_names_the_line(old, new, joint, message):
    text = GOOD + IDENTIFIED.replace(old, new)
    expect_error(text, line_of(text, new.strip()), joint, message)
