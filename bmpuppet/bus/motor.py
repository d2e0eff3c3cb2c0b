"""The emulated servo's shaft as a DC motor under the firmware's position controller.

Every control period (`motor_params.CONTROL_PERIOD_S`) the firmware steps its profile
(the reference, `motion_profile`), then computes a PWM duty from the error between the
reference and the shaft, in encoder pulses (e-Manual, Position PID Gain(80, 82, 84),
Feedforward 1st/2nd Gains(88, 90)):

    pwm = P/128 e + I/65536 sum(e) + D/16 (e - e_prev) + FF1/4 dref + FF2/4 ddref

clipped to PWM Limit (885 = 100 % duty; the sum stops growing while clipped: anti-windup).
The motor sees duty * supply volts; its current is (V - ke w) / R (the winding's inductance is
left out: its time constant is far below the period), clipped to Current Limit on the models
that measure current; the shaft accelerates by kt I plus the load's torque, less Coulomb and
viscous friction, over the armature's inertia plus the load's. Static friction holds the shaft
while the net torque is below it. The integration step is the control period: fixed, so the
motion depends only on the injected clock. An output saturated for `OVERLOAD_SECONDS` while the
shaft is not gaining on the reference trips the overload error, as the firmware does.
"""

from __future__ import annotations

import math

from bmpuppet.bus.control_table import ServoModel
from bmpuppet.bus.follower import Drive, JointLoad
from bmpuppet.bus.motion_profile import Profile, Reference
from bmpuppet.bus.motor_params import (CONTROL_PERIOD_S, FULL_PWM, OVERLOAD_SECONDS, TICKS_PER_RAD, MotorParams,
                                       motor_params)

MAX_STEPS = 200_000      # per call (200 s); a longer gap is spent standing where the motion left it
STALL_FRACTION = 0.05    # below this fraction of the no-load speed toward the reference, the shaft is not gaining


class MotorFollower:
    """One servo's motor (`params`: the e-Manual's for its model and voltage unless given, as
    `motor_params.identified_params` gives a measured one), controller state and overload detection."""

    reference_speed_cap = math.inf    # the profile is the firmware's; the motor alone limits the speed

    def __init__(self, model: ServoModel, voltage: float, params: MotorParams | None = None) -> None:
        self.params = params or motor_params(model.name, voltage)
        self.voltage = voltage
        self.position = 0.0      # ticks
        self.velocity = 0.0      # ticks/s
        self.pwm = 0.0
        self.current = 0.0
        self.overloaded = False
        self._omega = 0.0        # rad/s
        self._error = 0.0        # pulses, the last period's
        self._sum = 0.0          # summed error, pulses
        self._saturated_for = 0.0
        self._pending = 0.0      # seconds not yet integrated (less than a period)

    def reset(self, position: float) -> None:
        self.position, self.velocity, self._omega = position, 0.0, 0.0
        self.pwm = self.current = 0.0
        self._error = self._sum = self._saturated_for = self._pending = 0.0
        self.overloaded = False

    def follow(self, reference: Reference, goal: float, profile: Profile, drive: Drive, load: JointLoad,
               dt: float) -> None:
        h = CONTROL_PERIOD_S
        self._pending += dt
        steps = int(self._pending / h + 1e-9)
        self._pending = max(0.0, self._pending - steps * h)
        law = _Law(self.params, drive, load, self.voltage, h)
        steps = min(steps, MAX_STEPS)
        for done in range(1, steps + 1):
            before = (reference.position, reference.velocity, self.position, self._omega, self._error)
            self._step(reference, goal, profile, law, h)
            if self.overloaded:
                return
            if law.holds and before == (reference.position, reference.velocity, self.position, self._omega,
                                        self._error):
                self._hold_still((steps - done) * h)
                return

    def _hold_still(self, seconds: float) -> None:
        """Held still by friction with nothing changing, every later period is the same: only the
        overload detection's clock runs on."""
        if self._saturated_for > 0.0:
            self._saturated_for += seconds
            self.overloaded = self._saturated_for >= OVERLOAD_SECONDS

    def _step(self, reference: Reference, goal: float, profile: Profile, law: _Law, h: float) -> None:
        previous_velocity = reference.velocity
        if reference.position != goal or reference.velocity != 0.0:
            reference.advance(goal, profile, h)
        error = reference.position - self.position
        change = error - self._error
        self._error = error
        unclipped = (law.kp * error + law.ki * (self._sum + error) + law.kd * change
                     + law.kf1 * reference.velocity + law.kf2 * (reference.velocity - previous_velocity))
        pwm = max(-law.pwm_limit, min(law.pwm_limit, unclipped))
        if pwm == unclipped:
            self._sum += error
        omega = self._omega
        current = max(-law.amps, min(law.amps, (pwm * law.volts_per_pwm - law.ke * omega) / law.resistance))
        drive_torque = law.kt * current + law.load
        if omega == 0.0 and abs(drive_torque) <= law.coulomb:
            new_omega = 0.0
        else:
            direction = math.copysign(1.0, omega if omega != 0.0 else drive_torque)
            new_omega = omega + h * (drive_torque - law.coulomb * direction - law.viscous * omega) / law.inertia
            if omega != 0.0 and (new_omega > 0.0) != (omega > 0.0):
                new_omega = 0.0  # friction stops the shaft; it starts again only past static friction
        self._omega = new_omega
        self.velocity = new_omega * TICKS_PER_RAD
        self.position += self.velocity * h
        self.pwm, self.current = pwm, current
        gaining = self.velocity * math.copysign(1.0, error) > law.stall_speed
        if law.pwm_limit > 0 and abs(pwm) >= law.pwm_limit and not gaining:
            self._saturated_for += h
            self.overloaded = self._saturated_for >= OVERLOAD_SECONDS
        else:
            self._saturated_for = 0.0


class _Law:
    """The constants of one `follow` call: gains per pulse, limits, the motor in SI units."""

    def __init__(self, p: MotorParams, drive: Drive, load: JointLoad, voltage: float, h: float) -> None:
        self.kp = drive.p_gain / p.spec.p_divisor
        self.ki = drive.i_gain / 65536
        self.kd = drive.d_gain / 16
        self.kf1 = drive.ff1_gain / 4 * h          # per pulse of reference change in a period
        self.kf2 = drive.ff2_gain / 4 * h
        self.pwm_limit = float(drive.pwm_limit)
        unit = p.spec.current_unit
        self.amps = math.inf if drive.current_limit is None or unit is None else drive.current_limit * unit
        self.volts_per_pwm = voltage / FULL_PWM
        self.ke, self.kt, self.resistance = p.ke, p.kt, p.resistance
        self.coulomb, self.viscous = p.coulomb, p.viscous
        self.inertia = p.armature + load.inertia
        self.load = load.torque
        self.stall_speed = STALL_FRACTION * p.no_load_ticks_per_s
        self.holds = drive.i_gain == 0          # without I, a shaft at rest stays at rest
