"""What a gait asks of each servo beyond speed: torque against the limbs' weight.

The torque a joint needs over a gait cycle is gravity's on what it carries in each pose plus
that load's inertia times the joint's angular acceleration (played at a tempo, accelerations
scale with its square). The e-Manual advises loads of at most 1/5 of the stall torque for
stable motion ("Stable motions are possible with robots designed for loads with 1/5 or less
of the stall torque"); above it a joint is named. How far a joint lags its goals is
control.tracking_forecast's, with the lead a run sends.
"""

from __future__ import annotations

import numpy as np

from bmpuppet.bus.motor_params import stall_torque
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import Calibration
from bmpuppet.puppet.joint_loads import joint_loads

ADVISED_FRACTION = 0.2


def peak_torques(cal: Calibration, angles: np.ndarray, fps: float, tempo: float) -> dict[str, float]:
    """Per joint of a looping cycle of (N, 8) joint angles (degrees) played at `tempo`: the peak
    torque (N m) it needs. Empty when `cal` gives no masses."""
    if cal.masses is None:
        return {}
    looped = np.concatenate([angles[-1:], angles, angles[:1]])
    rate = fps * tempo
    speed = np.radians(np.diff(looped, axis=0)) * rate                 # (N + 1, 8) rad/s between frames
    accel = np.diff(speed, axis=0) * rate                              # (N, 8) rad/s^2 at each frame
    gravity, inertia = joint_loads(angles, cal.segments, cal.masses)
    torque = gravity - inertia * accel                                 # what the servo must supply
    return {name: float(np.abs(torque[:, i]).max()) for i, name in enumerate(JOINT_NAMES)}


def advised_torque(cal: Calibration) -> float:
    """1/5 of the model's stall torque at the puppet's supply voltage (N m)."""
    return ADVISED_FRACTION * stall_torque(cal.model, cal.supply_voltage)


def torque_misfits(cal: Calibration, gait: str, torques: dict[str, float]) -> list[str]:
    """The joints that need more than the advised torque in `gait`, each with what to do."""
    limit = advised_torque(cal)
    stall = stall_torque(cal.model, cal.supply_voltage)
    return [f"{name} needs {torque:.2f} N m in {gait}, above 1/5 of the {cal.model}'s {stall:.2f} N m stall torque "
            f"at {cal.supply_voltage:g} V ({limit:.2f}, the e-Manual's advised load): lighten or shorten the limb, or "
            "use a stronger servo" for name, torque in torques.items() if torque > limit]
