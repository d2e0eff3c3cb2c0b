"""The lead: the lag it is taken from, the frames it reads ahead, the goals it sends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bmpuppet.assets import EXAMPLE_CALIBRATION
from bmpuppet.bus.motor_params import (CONTROL_PERIOD_S, FULL_PWM, motor_params, ramp_lag_seconds, stiffness,
                                       velocity_feedforward)
from bmpuppet.control.lead import (FEEDFORWARD_SHARE, Lead, choose_lead, feedforward_gain, meant_goal, parse_lead,
                                   pose_ticks, servo_lag)
from bmpuppet.control.tempo import MotionTime, led_bound
from bmpuppet.errors import InputError
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import TickMapper, load_calibration

N = len(JOINT_NAMES)


def test_parse_lead_words_numbers_and_bad_values():
    assert parse_lead("auto") is None
    assert parse_lead("off") == 0.0
    assert parse_lead("40") == 40.0
    for bad in ("soon", "-5", "300", "nan"):
        with pytest.raises(InputError, match="--lead"):
            parse_lead(bad)


def test_first_order_lag_follows_a_ramp_tau_behind():
    # dy/dt = (r - y) / tau with r = v t: y -> v (t - tau); integrated by hand with Euler steps.
    tau, v, h = 0.04, 100.0, 1e-5
    y, t = 0.0, 0.0
    while t < 0.5:
        y += h * (v * t - y) / tau
        t += h
    assert v * t - y == pytest.approx(v * tau, rel=1e-3)


def test_motor_ramp_lag_is_its_closed_form():
    # P torque K e meets back-EMF and viscous friction (kt ke / R + b) w: e / w = (kt ke / R + b) / K.
    p = motor_params("xl430-w250", 12.0)
    k = p.kt * 12.0 * (640 / 128) * (4096 / (2 * math.pi)) / (885 * p.resistance)
    assert stiffness("xl430-w250", 12.0, 640) == pytest.approx(k)
    assert ramp_lag_seconds("xl430-w250", 12.0, 640) == pytest.approx((p.kt * p.ke / p.resistance + p.viscous) / k)


def test_simulated_lag_is_the_motor_lag_plus_the_profile_less_the_tick_tracking_allows():
    # The goal steps once a tick; the profile (at ~290 deg/s) makes each step a ramp, which the
    # motor follows (kt ke / R + b) / K behind; tracking reads a tick (41.7 ms) later. At half of
    # 290 deg/s the staircase through the profile stands about T/2 + v T / (2 * 290) = 20.8 + 10.4
    # ms behind the ramp, so the lag tracking sees is about 41 + 31 - 42 = 30 ms; the motor's
    # transient and Coulomb friction add a few ms (measured 33.8): within 6 ms of it.
    cal = load_calibration(EXAMPLE_CALIBRATION)
    motor = ramp_lag_seconds(cal.model, cal.supply_voltage, 640)
    period = 1 / 24
    expected = motor + period / 2 + 0.5 * period / 2 - period
    for joint in ("hip_r", "elbow_l"):
        assert servo_lag(cal, joint, 24.0) == pytest.approx(expected, abs=0.006)


def test_full_velocity_feedforward_meets_back_emf_and_viscous_friction():
    # FF1/4 PWM units per pulse the reference moves in a 1 ms period: at w rad/s the term's duty
    # times the supply is the (ke + R b / kt) w volts the motor needs to turn at w against both.
    p = motor_params("xl430-w250", 12.0)
    w = 3.0
    pwm = velocity_feedforward("xl430-w250", 12.0) / 4 * w * 4096 / (2 * math.pi) * CONTROL_PERIOD_S
    assert pwm * 12.0 / FULL_PWM == pytest.approx((p.ke + p.resistance * p.viscous / p.kt) * w)


def test_auto_gives_the_servos_feedforward_and_a_shorter_lead_for_it():
    cal = load_calibration(EXAMPLE_CALIBRATION)
    auto = choose_lead(cal, None, "motor", 24.0)
    full = velocity_feedforward(cal.model, cal.supply_voltage)
    assert auto.feedforward_1st == feedforward_gain(cal) == round(FEEDFORWARD_SHARE * full)
    assert 0.015 < auto.seconds.min() and auto.seconds.max() < servo_lag(cal, "hip_r", 24.0) - 0.005
    assert "Feedforward 1st Gain" in auto.sentence()
    for other in (choose_lead(cal, 0.0, "motor", 24.0), choose_lead(cal, 30.0, "motor", 24.0),
                  choose_lead(cal, None, "ideal", 24.0)):
        assert other.feedforward_1st == 0


def test_auto_lead_is_said_when_it_cannot_apply():
    cal = load_calibration(EXAMPLE_CALIBRATION)
    ideal = choose_lead(cal, None, "ideal", 24.0)
    assert not ideal.active and ideal.notes
    assert choose_lead(cal, 25.0, "motor", 24.0).seconds == pytest.approx(np.full(N, 0.025))


def test_lead_frames_follow_the_tempo():
    lead = Lead.fixed(50.0)
    assert lead.frames(0.5, 24.0) == pytest.approx(np.full(N, 0.05 * 24 * 0.5))
    assert lead.describe() == "lead 50 ms"
    assert Lead.fixed(0).describe() == "lead off"


class FakeNetwork:
    """Frames whose every angle is label * 1000 + index: which gait made a frame reads off it."""

    def __init__(self) -> None:
        self.label = 1
        self.index = 0

    def step(self):
        angles = np.full(N, self.label * 1000.0 + self.index)
        self.index += 1
        return np.zeros((15, 2)), angles

    def preview(self, count):
        return [np.full(N, self.label * 1000.0 + self.index + i) for i in range(count)]


def test_led_angles_never_come_from_the_old_gait_after_a_change():
    # The network changes label at tick 10; frames pulled before it were made under label 1 (and
    # will be played), every later one is label 2's. The led pose, 2.5 frames ahead, must lie
    # between the two frames around it as they will really be made.
    net = FakeNetwork()
    motion = MotionTime(net.step)
    made_before_change = math.inf
    for tick in range(24):
        if tick == 10:
            net.label = 2
            made_before_change = net.index
        if tick:
            motion.advance(0.5)
        ahead = motion.angles_ahead(np.full(N, 2.5), net.preview)

        def frame(i, change=made_before_change):
            return (1 if i < change else 2) * 1000.0 + i
        position = motion.position + 2.5
        low = math.floor(position)
        expected = frame(low) + (position - low) * (frame(low + 1) - frame(low))
        assert ahead == pytest.approx(np.full(N, expected))


def test_led_bound_counts_the_lead_growing_with_the_tempo():
    # A goal 1 frame per unit of tempo ahead, standing 0.5 frame ahead, may move 1 frame:
    # T + T - 0.5 <= 1, so T <= 0.75.
    assert led_bound(np.full(N, 1.0), np.full(N, 0.5), np.full(N, 1.0)) == pytest.approx(0.75)


def test_a_led_goal_never_passes_a_limit():
    cal = load_calibration(EXAMPLE_CALIBRATION)
    mapper = TickMapper(cal, 24.0)
    high = np.array([cal.joints[name].max_deg for name in JOINT_NAMES])
    net_angles = [high - 10 + 4 * i for i in range(6)]      # runs 10 deg past every upper limit
    motion = MotionTime(lambda: (np.zeros((15, 2)), net_angles.pop(0)))
    ahead = motion.angles_ahead(np.full(N, 4.0), lambda n: [net_angles.pop(0) for _ in range(n)])
    assert np.all(ahead > high)
    goal = mapper(ahead)
    top = pose_ticks(cal)(high)
    for name in JOINT_NAMES:
        sid = cal.joints[name].servo_id
        assert goal[sid] == top[sid]


def test_tracking_is_set_against_the_un_led_pose_but_a_capped_joint_keeps_the_goal_sent():
    cal = load_calibration(EXAMPLE_CALIBRATION)
    ticks_per_deg = 4096 / 360
    knee_r, hip_l = cal.joints["knee_r"], cal.joints["hip_l"]
    angles = np.array([(j.min_deg + j.max_deg) / 2 for j in (cal.joints[name] for name in JOINT_NAMES)])
    goal = {cal.joints[name].servo_id: 1000 + i for i, name in enumerate(JOINT_NAMES)}    # the led goals sent
    meant = meant_goal(cal)(goal, angles, ("knee_r",))
    assert meant[knee_r.servo_id] == goal[knee_r.servo_id]                 # held back by the cap: as sent
    middle = (hip_l.min_deg + hip_l.max_deg) / 2                           # the un-led pose, by hand
    assert meant[hip_l.servo_id] == round(hip_l.zero_ticks + hip_l.direction * middle * ticks_per_deg)
    past = angles.copy()
    past[JOINT_NAMES.index("hip_l")] = hip_l.max_deg + 30                   # past its limit: the limit
    assert meant_goal(cal)(goal, past, ())[hip_l.servo_id] == round(hip_l.zero_ticks
                                                                    + hip_l.direction * hip_l.max_deg * ticks_per_deg)


def _run(lead_ms, seconds=30.0, tempo=None, schedule="walk_a@0,run@240,walk_b@480"):
    from bmpuppet.control.commands import NoCommands
    from bmpuppet.control.session import BusOptions, RunOptions, run_puppet
    records = []
    options = RunOptions(bus=BusOptions(mock=True, clock="virtual", feedback_every=1), seconds=seconds,
                         schedule=schedule, lead_ms=lead_ms, tempo=tempo)
    summary = run_puppet(options, NoCommands(), [lambda record, totals: records.append(record)])
    return summary, records


def test_after_a_gait_change_the_led_pose_is_the_one_played_later():
    # Tempo 0.5 and a lead of 2 frames (2 / (24 * 0.5) s): the pose sent ahead at tick k is the
    # pose played at tick k + 4, also across the change at tick 48 (the preview restarts there),
    # except on the 4 ticks before it, whose future the network learns only at the change.
    summary, records = _run(1000 * 2 / 12, seconds=4.0, tempo=0.5, schedule="walk_a@0,run@48")
    cal = load_calibration(EXAMPLE_CALIBRATION)
    played = {r.tick: r.angles for r in records}
    sent = {r.tick: r for r in records}
    checked = 0
    for k in range(8, 92):
        if 44 <= k < 48:
            continue
        mapper_goal = sent[k].goal
        assert sent[k].lead_ms["hip_r"] == pytest.approx(1000 * 2 / 12, abs=0.01)
        expected = pose_ticks(cal)(played[k + 4])
        free = [cal.joints[name].servo_id for name in JOINT_NAMES if name not in sent[k].capped]
        assert all(abs(mapper_goal[sid] - expected[sid]) <= 1 for sid in free), k
        checked += len(free)
    # a fixed tempo does not slow the change into run, whose fastest joints are capped at tempo 0.5
    # (auto plays it at 0.29): 576 of the 640 goals are free with the shipped model
    assert checked > 0.8 * 80 * N


def test_auto_lead_halves_tracking_on_the_shipped_model_without_more_caps():
    # The run (30 s, feedback every tick, walk_a, run, walk_b). Measured p99 ratios auto /
    # off: hip_r 0.29, knee_r 0.22, shoulder_r 0.20, elbow_r 0.26, hip_l 0.28, knee_l 0.27,
    # shoulder_l 0.20, elbow_l 0.39 (the position lead alone left elbow_l at 0.59: the few ticks
    # of the transition into run; the feedforward lets it follow them). Bound 0.45 for every joint.
    off, _ = _run(0.0)
    auto, records = _run(None)
    for name in JOINT_NAMES:
        ratio = auto.tracking.stats[name].percentile(99) / off.tracking.stats[name].percentile(99)
        assert ratio <= 0.45, (name, ratio)
    assert auto.telemetry.caps <= off.telemetry.caps
    assert auto.telemetry.clamps <= off.telemetry.clamps
    assert records[-1].lead_ms["knee_l"] > 20
