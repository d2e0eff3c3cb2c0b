"""The tracking a motion will have at a tempo, predicted before it is played.

Auto tempo (control.tempo) and `check-calibration --gaits` choose the largest tempo at which
the predicted tracking p99 of every joint, with the run's lead, stays under --max-tracking-deg,
as well as within the speed limits. A tracking monitor only says afterwards that a joint lagged;
this says beforehand how fast a gait can be played true.

The prediction treats each servo as linear about its motion, which its controller is below
saturation: the response to any goal sequence is the sum of its responses to each tick's goal
change, so one step response per joint, recorded on the servo model (control.servo_model,
with the run's feedforward and the joint's motor from the servo figures) without Coulomb
friction, gives the shaft's path for any motion at any tempo with one convolution. Two terms
the linear part leaves out are added as the equations give them: the sag, gravity's torque on
the limb in each pose over the controller's stiffness (bus.motor_params.stiffness), and
friction's dead band, Coulomb friction over the same stiffness, which can leave the shaft that
far short in either direction and is added to every frame's error (the weaker end). Tracking is
measured as the loop measures it: the shaft a tick after each goal against the pose the tick
meant, which the lead does not move (control.lead.meant_goal).
"""

from __future__ import annotations

import math

import numpy as np

from bmpuppet.bus.control_table import MODELS
from bmpuppet.bus.motor_params import stiffness
from bmpuppet.control.lead import LAG_SPEED_SHARE, Lead
from bmpuppet.control.servo_model import follow_goals
from bmpuppet.control.tempo import TrackingFit
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import DEG_PER_TICK, Calibration
from bmpuppet.puppet.joint_loads import joint_loads
from bmpuppet.puppet.servo_figures import ServoFigures

SETTLE_SECONDS = 1.5    # the step response is recorded this long; the shaft is settled after it
WARM_TICKS = 24         # a forecast's first second is left out: the servo's state before it is not known
BISECTIONS = 8          # halvings of the tempo interval: within 0.004 of the bound's tempo
PERCENTILE = 99.0


class TrackingForecast:
    """Each joint's predicted tracking for joint angles played at a tempo, under `lead`."""

    def __init__(self, cal: Calibration, figures: ServoFigures, lead: Lead, fps: float) -> None:
        self.cal = cal
        self.fps = float(fps)
        self.lead_seconds = np.asarray(lead.seconds, dtype=float)
        p_gain = MODELS[cal.model].reg("Position P Gain").default
        ticks = round(SETTLE_SECONDS * fps)
        shortfall, band, per_rad = [], [], []
        for name in JOINT_NAMES:
            params = figures.params[name]
            step = max(1.0, round(LAG_SPEED_SHARE * cal.joints[name].max_speed_dps / fps / DEG_PER_TICK))
            shaft = follow_goals(cal, name, np.full(ticks, step), fps, lead.feedforward_1st, params, friction=False)
            shortfall.append(1.0 - shaft / step)
            k = stiffness(cal.model, cal.supply_voltage, p_gain, params)
            band.append(math.degrees(params.coulomb / k))
            per_rad.append(k)
        self.shortfall = np.array(shortfall)         # (8, ticks): how far short of a unit step, a tick after it
        self.dead_band_deg = np.array(band)
        self.stiffness = np.array(per_rad)           # N m per radian

    def p99(self, angles: np.ndarray, tempo: float) -> np.ndarray:
        """Per joint, the predicted tracking p99 (degrees) of the (N, 8) joint angles of network
        frames played at `tempo` frames a tick, each joint's goal led by its lead; the first
        WARM_TICKS are left out. Needs frames for at least WARM_TICKS + 1 ticks plus the lead."""
        angles = np.asarray(angles, dtype=float)
        lead_frames = self.lead_seconds * self.fps * tempo
        count = int((len(angles) - 1 - lead_frames.max()) / tempo) + 1
        if count <= WARM_TICKS:
            raise ValueError(f"{len(angles)} frames are too few for a forecast at tempo {tempo:g}")
        frames = np.arange(len(angles))
        times = np.arange(count) * tempo
        meant = np.stack([np.interp(times, frames, angles[:, j]) for j in range(len(JOINT_NAMES))], axis=1)
        goals = np.stack([np.interp(times + lead_frames[j], frames, angles[:, j]) for j in range(len(JOINT_NAMES))],
                         axis=1)
        changes = np.diff(goals, axis=0, prepend=goals[:1])
        shaft = goals - np.stack([np.convolve(changes[:, j], self.shortfall[j])[:count]
                                  for j in range(len(JOINT_NAMES))], axis=1)
        error = np.abs(shaft + self._sag_deg(meant) - meant)[WARM_TICKS:] + self.dead_band_deg
        return np.percentile(error, PERCENTILE, axis=0)

    def _sag_deg(self, angles: np.ndarray) -> np.ndarray:
        """Degrees of flexion gravity holds each joint off its goal in each pose (0 without masses)."""
        if self.cal.masses is None:
            return np.zeros_like(angles)
        torque = joint_loads(angles, self.cal.segments, self.cal.masses)[0]
        return np.degrees(torque / self.stiffness)

    def fit(self, angles: np.ndarray, bound_deg: float, lowest: float, upper: float) -> TrackingFit:
        """The largest tempo from `lowest` up to `upper` whose predicted p99 of every joint stays
        within `bound_deg`; `upper`, out of reach, when not even `lowest` does (TrackingFit)."""
        def worst(tempo: float) -> tuple[float, str]:
            p99 = self.p99(angles, tempo)
            return float(p99.max()), JOINT_NAMES[int(p99.argmax())]

        at_upper, joint = worst(upper)
        if at_upper <= bound_deg:
            return TrackingFit(upper, None, at_upper)
        low, high = lowest, upper
        at_low, low_joint = worst(low)
        if at_low > bound_deg or high <= low:
            return TrackingFit(upper, low_joint, at_low, out_of_reach=True)
        for _ in range(BISECTIONS):
            middle = 0.5 * (low + high)
            value, name = worst(middle)
            if value <= bound_deg:
                low, at_low = middle, value
            else:
                high, joint = middle, name
        return TrackingFit(low, joint, at_low)
