"""The lead: each joint's goal sent ahead of the motion by its servo's lag.

A servo under its position controller lags its goal: the firmware's profile turns each tick's
goal step into a ramp, and the motor settles behind a ramp by the error whose torque meets
back-EMF and friction. So the loop sends each joint the pose the motion will be at `lead`
seconds later (lead_frames = lead_s * fps * tempo network frames ahead), read from the frames
that will really be played: those already made, then the network's preview under the present
label, which restarts at every gait, blend or filter change (control.tempo.MotionTime
.angles_ahead). Held, there is no lead. The led pose goes through the same clamp and speed cap
as any goal (puppet.calibration.TickMapper), so it never passes a joint's limits.

`auto` also gives the servos velocity feedforward (Feedforward 1st Gain, written by the safe
start's configure): FEEDFORWARD_SHARE of the gain whose term alone meets the motor's back-EMF
and viscous friction at the reference's speed (bus.motor_params.velocity_feedforward), so the P
term needs a smaller error to move the shaft and the servo follows a fast reversal the position
lead alone could not (a pose sent ahead is still a pose the servo must catch up with). It then
takes each joint's lead from a short simulation of its servo's model at start (`servo_lag`: the
DC motor of bus.motor, with the figures `identify` measured where the calibration has them
(puppet.servo_figures), under the firmware's profile and PID with the gains the servos hold, that
feedforward among them), measured as tracking is measured; `off` is neither; a number of
milliseconds is the same lead for every joint, without feedforward. The closed form for the
motor alone, a ramp followed (kt ke / R + b) / K seconds behind (bus.motor_params
.ramp_lag_seconds, 41 ms on the example puppet without feedforward), leaves out what the loop
adds and removes: the goal steps once a tick through the profile, and tracking reads the servo a
tick after the goal.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from bmpuppet.bus.control_table import MODELS
from bmpuppet.bus.motor_params import MotorParams, motor_params, velocity_feedforward
from bmpuppet.control.servo_model import follow_goals
from bmpuppet.errors import InputError
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import DEG_PER_TICK, Calibration, to_ticks
from bmpuppet.puppet.servo_figures import ServoFigures, servo_figures

MAX_LEAD_MS = 250.0     # a fixed lead beyond this sends goals of a pose the servo has no reason to be at
LAG_SPEED_SHARE = 0.5   # auto measures each servo's lag at half its max_speed_dps: the lag varies
                        # 33-44 ms over 30-280 deg/s on the example puppet, least in the middle
SIM_SECONDS = 2.0       # of the motor model at start, per joint
FEEDFORWARD_SHARE = 0.3  # of the full velocity feedforward: the profile runs each tick's goal step at
                         # Profile Velocity (the fastest joint's max_speed_dps) and then stands, so the
                         # reference's velocity is mostly above the motion's and the full gain pushes the
                         # shaft past it. On the example puppet 0.18-0.43 halve every joint's p99 alike
                         # (elbow_l 0.39 of off), the full gain brings shoulder_l to 0.45


def parse_lead(text: str) -> float | None:
    """`auto` -> None, `off` -> 0, or a fixed lead in milliseconds (0..MAX_LEAD_MS)."""
    word = text.strip().lower()
    if word == "auto":
        return None
    if word == "off":
        return 0.0
    try:
        value = float(word)
    except ValueError:
        raise InputError(f"--lead must be auto, off or a number of milliseconds, got {text!r}") from None
    return check_lead(value)


def check_lead(ms: float) -> float:
    """`ms` if it is a lead the loop sends (0..MAX_LEAD_MS milliseconds), else InputError."""
    if not (math.isfinite(ms) and 0.0 <= ms <= MAX_LEAD_MS):
        raise InputError(f"--lead must be between 0 and {MAX_LEAD_MS:g} ms, got {ms:g}")
    return ms


@dataclass(frozen=True)
class Lead:
    """Each joint's lead in seconds (JOINT_NAMES order), how it was chosen (`auto`, `off` or
    `fixed`), what the user must be told about it once (a lag the model does not know), and the
    Feedforward 1st Gain the servos get (0: none)."""

    seconds: np.ndarray
    mode: str
    notes: tuple[str, ...] = ()
    feedforward_1st: int = 0

    @classmethod
    def fixed(cls, ms: float) -> Lead:
        """The same lead for every joint; 0 is off."""
        seconds = np.full(len(JOINT_NAMES), check_lead(ms) / 1e3)
        return cls(seconds, "off" if ms == 0 else "fixed")

    @property
    def active(self) -> bool:
        return bool(np.any(self.seconds > 0))

    def frames(self, tempo: float, fps: float) -> np.ndarray:
        """Each joint's lead in network frames at this tempo: its seconds of wall time played
        at `tempo` frames a tick, `fps` ticks a second."""
        return self.seconds * fps * max(0.0, tempo)

    def ms(self, scale: float) -> dict[str, float]:
        """The lead each joint got on a tick, at `scale` of its full lead (0 held, rising to 1 as
        the motion starts), in milliseconds."""
        return {name: round(float(s) * scale * 1e3, 2) for name, s in zip(JOINT_NAMES, self.seconds)}

    def describe(self) -> str:
        """`lead off`, `lead 40 ms`, `lead auto 38 ms` or `lead auto 36-41 ms`."""
        if not self.active:
            return "lead off" if self.mode != "auto" else "lead auto 0 ms"
        low, high = self.seconds.min() * 1e3, self.seconds.max() * 1e3
        amount = f"{low:.0f} ms" if round(low) == round(high) else f"{low:.0f}-{high:.0f} ms"
        return f"lead {'auto ' if self.mode == 'auto' else ''}{amount}"

    def sentence(self) -> str:
        """The summary's line: the lead of each joint."""
        if not self.active:
            return "Lead off: goals are the pose of the tick." if self.mode != "auto" else \
                "Lead auto: 0 ms for every joint."
        per_joint = "; ".join(f"{name} {s * 1e3:.0f}" for name, s in zip(JOINT_NAMES, self.seconds))
        how = "auto, from each servo's model" if self.mode == "auto" else "fixed"
        feedforward = f"; Feedforward 1st Gain {self.feedforward_1st}" if self.feedforward_1st else ""
        return f"Lead {how}, in ms (goals sent that far ahead of the motion): {per_joint}{feedforward}."


def pose_ticks(cal: Calibration) -> Callable[[np.ndarray], dict[int, int]]:
    """(8,) degrees -> servo ID -> ticks, clamped to the limits but neither speed-capped nor
    counted: where a pose lies on the servos."""
    joints = [cal.joints[name] for name in JOINT_NAMES]
    low, high = np.array([j.min_deg for j in joints]), np.array([j.max_deg for j in joints])

    def ticks(angles: np.ndarray) -> dict[int, int]:
        clamped = np.clip(np.asarray(angles, dtype=float), low, high)
        return {j.servo_id: int(np.rint(to_ticks(a, j.zero_ticks, j.direction))) for j, a in zip(joints, clamped)}
    return ticks


MeantGoal = Callable[[Mapping[int, int], np.ndarray, Sequence[str]], dict[int, int]]


def meant_goal(cal: Calibration) -> MeantGoal:
    """(goal sent, un-led angles, joints the speed cap held back) -> what the tick meant, which
    tracking is set against: the un-led pose (clamped), so that a lead cannot make tracking look
    better by moving what it is measured against; but a joint the speed cap held back keeps the
    goal sent, as it would with no lead (the cap warns of its own, and its gap is not a lag)."""
    ticks = pose_ticks(cal)
    ids = {name: cal.joints[name].servo_id for name in JOINT_NAMES}

    def meant(goal: Mapping[int, int], angles: np.ndarray, capped: Sequence[str]) -> dict[int, int]:
        held_back = {ids[name] for name in capped}
        return {sid: goal[sid] if sid in held_back else pose for sid, pose in ticks(angles).items()}
    return meant


def choose_lead(cal: Calibration, fixed_ms: float | None, dynamics: str, fps: float,
                figures: ServoFigures | None = None) -> Lead:
    """The run's lead: `fixed_ms` for every joint, or auto (None) from each servo's model, the
    identified one where the calibration has it (`figures`, default puppet.servo_figures)."""
    if fixed_ms is not None:
        return Lead.fixed(fixed_ms)
    if dynamics == "ideal":
        return Lead(np.zeros(len(JOINT_NAMES)), "auto", ("lead auto: 0 ms, the --dynamics ideal servos land on "
                                                         "their goal within the tick",))
    try:
        motor_params(cal.model, cal.supply_voltage)
    except InputError as exc:
        return Lead(np.zeros(len(JOINT_NAMES)), "auto", (f"lead auto: 0 ms, the servos' lag is unknown ({exc}); "
                                                         "give --lead MS to send goals ahead",))
    figures = figures or servo_figures(cal)
    feedforward = feedforward_gain(cal)
    return Lead(np.array([servo_lag(cal, name, fps, feedforward, figures.params[name]) for name in JOINT_NAMES]),
                "auto", feedforward_1st=feedforward)


def feedforward_gain(cal: Calibration) -> int:
    """The Feedforward 1st Gain auto gives the servos: FEEDFORWARD_SHARE of the one that meets
    their motor's back-EMF and viscous friction, within the register's range."""
    register = MODELS[cal.model].reg("Feedforward 1st Gain")
    full = velocity_feedforward(cal.model, cal.supply_voltage)
    return int(min(register.hi or 0, round(FEEDFORWARD_SHARE * full)))


def servo_lag(cal: Calibration, joint: str, fps: float, feedforward_1st: int = 0, params: MotorParams | None = None,
              seconds: float = SIM_SECONDS) -> float:
    """Seconds joint `joint`'s servo (motor `params`, the model's by default; control.servo_model)
    stays behind a ramp at LAG_SPEED_SHARE of its max_speed_dps, measured as the loop measures
    tracking: present position a tick after a goal against that goal, averaged over the second
    half of `seconds` (after the start's transient)."""
    speed = LAG_SPEED_SHARE * cal.joints[joint].max_speed_dps / DEG_PER_TICK      # ticks/s
    ramp = speed * np.arange(max(4, round(seconds * fps))) / fps
    behind = (ramp - follow_goals(cal, joint, np.round(ramp), fps, feedforward_1st, params))[len(ramp) // 2:]
    return max(0.0, float(np.mean(behind)) / speed)
