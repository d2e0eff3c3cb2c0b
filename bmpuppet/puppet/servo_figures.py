"""Which motor each joint's servo is: the figures `identify` measured on the puppet, else the example's.

The lead, auto tempo, `check-calibration --gaits` and the emulated chain of `--mock` all ask
how a joint's servo answers: how far it lags, how fast it can turn. Where the calibration's
`identified` section holds a joint's time constant and top speed, measured on the model and at
the supply voltage the calibration names, that joint's motor is the one that meets them
(bus.motor_params.identified_params, never kinder than either figure); every other joint keeps
the e-Manual's motor with the published fit's friction and time constant (bus.motor_params),
the example puppet's. `describe` says which, so a user knows what a prediction rests on.
A section measured on another model or at another voltage is not used, and the line says why.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from bmpuppet.bus.control_table import MODELS
from bmpuppet.bus.follower import FollowerFactory
from bmpuppet.bus.motor import MotorFollower
from bmpuppet.bus.motor_params import MotorParams, identified_params, motor_params, top_speed_dps
from bmpuppet.bus.servo_speed import no_load_dps
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.calibration import Calibration

SAME_VOLTS = 0.05       # an identification at a supply this close to the calibration's is taken as at it


@dataclass(frozen=True)
class ServoFigures:
    """Per joint (JOINT_NAMES): the motor its servo is and its top speed with no load (deg/s);
    which joints' figures were measured; and, when the identified section is there but not used,
    why."""

    params: dict[str, MotorParams]
    top_speed_dps: dict[str, float]
    identified: tuple[str, ...]
    unused_because: str | None = None

    def describe(self) -> str:
        """One line: whose figures each joint's servo predictions use."""
        example = [name for name in JOINT_NAMES if name not in self.identified]
        if not example:
            return "servo figures: identified on the puppet for every joint"
        source = "the example's (e-Manual and a published fit)"
        if self.unused_because:
            return f"servo figures: {source} for every joint; the identified section is not used: {self.unused_because}"
        if not self.identified:
            return (f"servo figures: {source} for every joint; `bmpuppet identify` measures the puppet's own "
                    "and writes them into the calibration")
        return (f"servo figures: identified on the puppet for {', '.join(self.identified)}; "
                f"{source} for {', '.join(example)}")

    def speed_limits(self, cal: Calibration) -> dict[str, float]:
        """Per joint, the fastest a gait may ask of it (deg/s): max_speed_dps, and no more than its
        servo's top speed (the calibration holds max_speed_dps to the e-Manual's; an identified
        servo may be slower)."""
        return {name: min(cal.joints[name].max_speed_dps, self.top_speed_dps[name])
                for name in JOINT_NAMES}

    def followers(self, cal: Calibration) -> dict[int, FollowerFactory]:
        """Per servo ID, what moves its emulated shaft: a DC motor with its joint's figures."""
        return {cal.joints[name].servo_id: functools.partial(_motor, params=self.params[name])
                for name in JOINT_NAMES}


def _motor(model, voltage: float, params: MotorParams) -> MotorFollower:
    return MotorFollower(model, voltage, params)


def servo_figures(cal: Calibration) -> ServoFigures:
    """The figures of `cal`'s servos: identified where measured on its model and supply, else the example's."""
    default = motor_params(cal.model, cal.supply_voltage)
    params = {name: default for name in JOINT_NAMES}
    top = {name: no_load_dps(cal.model, cal.supply_voltage) for name in JOINT_NAMES}
    found = cal.identified
    if found is None:
        return ServoFigures(params, top, ())
    if found.model != cal.model:
        return ServoFigures(params, top, (), f"it was measured on {found.model}, the calibration's servos are "
                                             f"{cal.model}: run `bmpuppet identify` again")
    if abs(found.supply_voltage - cal.supply_voltage) > SAME_VOLTS:
        return ServoFigures(params, top, (), f"it was measured at {found.supply_voltage:g} V, the calibration's "
                                             f"supply is {cal.supply_voltage:g} V: run `bmpuppet identify` again "
                                             "at that supply")
    p_gain = MODELS[cal.model].reg("Position P Gain").default
    measured = tuple(name for name in JOINT_NAMES if found.joint(name) is not None)
    for name in measured:
        figures = found.joints[name]
        params[name] = identified_params(cal.model, cal.supply_voltage, p_gain, figures.time_constant.value,
                                         figures.top_speed.value)
        top[name] = top_speed_dps(params[name], cal.supply_voltage)
    return ServoFigures(params, top, measured)
