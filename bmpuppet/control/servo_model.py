"""One joint's servo driven offline as the loop drives it: the prediction behind the lead and the tempo.

The lead (control.lead) and the tracking forecast (control.tracking_forecast) both need to know
how a joint's servo answers the goals the loop sends: one goal a tick, turned into a ramp at the
calibration's Profile Velocity by the firmware's profile and followed by the DC motor of
bus.motor under the model's default gains (the Feedforward 1st Gain the run writes), swinging
the inertia its limb has at the rest pose, with the motor the calibration's servo figures give
(puppet.servo_figures). `follow_goals` is that, read as tracking reads it: where the shaft is a
tick after each goal.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from bmpuppet.bus.control_table import MODELS
from bmpuppet.bus.follower import Drive, JointLoad
from bmpuppet.bus.motion_profile import Reference, profile_for
from bmpuppet.bus.motor import MotorFollower
from bmpuppet.bus.motor_params import MotorParams, motor_params
from bmpuppet.control.safety import profile_velocity
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import Calibration
from bmpuppet.puppet.joint_loads import joint_loads

_GAINS = ("Position P Gain", "Position I Gain", "Position D Gain", "Feedforward 1st Gain", "Feedforward 2nd Gain",
          "PWM Limit")


def follow_goals(cal: Calibration, joint: str, goals: np.ndarray, fps: float, feedforward_1st: int = 0,
                 params: MotorParams | None = None, friction: bool = True,
                 gravity: np.ndarray | None = None) -> np.ndarray:
    """Ticks where joint `joint`'s shaft is one tick after each of `goals` (ticks, one a tick at
    `fps`, from a shaft at rest at 0): motor `params` (the model's by default), Coulomb friction
    left out unless `friction`, and `gravity` (N m toward rising ticks, one a tick) when given."""
    model = MODELS[cal.model]
    params = params or motor_params(cal.model, cal.supply_voltage)
    follower = MotorFollower(model, cal.supply_voltage, params if friction else replace(params, coulomb=0.0))
    gains = {name: model.reg(name).default for name in _GAINS} | {"Feedforward 1st Gain": feedforward_1st}
    drive = Drive(*(gains[name] for name in _GAINS), None)
    rest = np.array([cal.rest_pose[name] for name in JOINT_NAMES])
    inertia = float(joint_loads(rest, cal.segments, cal.masses)[1][JOINT_NAMES.index(joint)]) if cal.masses else 0.0
    reference, period, velocity = Reference(0.0), 1.0 / fps, profile_velocity(cal)
    positions = np.empty(len(goals))
    for k, goal in enumerate(np.asarray(goals, dtype=float)):
        load = JointLoad(0.0 if gravity is None else float(gravity[k]), inertia)
        profile = profile_for(velocity, 0, follower.reference_speed_cap, goal - reference.position)
        follower.follow(reference, goal, profile, drive, load, period)
        positions[k] = follower.position
    return positions
