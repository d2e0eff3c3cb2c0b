"""Each servo model's motor and gearbox as data, every figure with its source.

The model is a DC motor seen at the output shaft (`motor`): torque kt*I, back-EMF ke*omega,
winding resistance R, the armature's inertia reflected through the gearbox, Coulomb and viscous
friction. The e-Manual gives, per model and rated supply voltage, the stall torque, the stall
current and the no-load speed; at the supply voltage those three are interpolated between the
rated points (in proportion to the voltage beyond them, as `servo_speed` does for the speed),
and with the friction three constants follow so that the model reproduces them exactly:

    R  = V / I_stall                         (at stall the shaft is still: no back-EMF)
    kt = (tau_stall + tau_c) / I_stall       (the motor also overcomes static friction at stall)
    ke = (V - R (tau_c + b w0) / kt) / w0    (at no load the motor torque equals the friction)

kt < ke at the output: the gearbox's efficiency is below one. The friction and the armature are
the motor's, set once at the highest rated point. Beyond the highest rated point (the XM430-W350
above 12 V, whose other points were not taken) the figures grow in proportion to the voltage,
which may be kinder than the motor.

Published identifications of Dynamixel servos (Rhoban BAM, "Extended Friction Models for the
Physics Simulation of Servo Actuators", arXiv 2410.08650, parameters in github.com/Rhoban/bam
params/*/m1.json, model m1 = Coulomb plus viscous friction):
  XL330  kt 0.3029 N m/A, R 3.368 ohm, armature 0.001725 kg m^2, friction 0.02056 N m,
         viscous 0.007825 N m s/rad: Coulomb 4.0 % of its 0.52 N m stall torque, viscous
         16 % of it at its 103 rev/min no-load speed, mechanical time constant
         armature R / kt^2 = 63 ms
  MX-64  kt 1.622, R 3.949, armature 0.01195, friction 0.0904, viscous 0.01169: Coulomb
         1.5 % of 6.0 N m, viscous 1.3 % at 63 rev/min, time constant 18 ms
  (cross-check, Dynaban's MX-64 model: R 4.07 ohm, ke 1.399 V s/rad, gear 172.08:1; the
  ke derived here for the XL430-W250 is 1.52 V s/rad, the same order.)
Nobody has published an XL430 or XM430 fit, so those two take the weaker, slower end of the
two fits: the XL330's friction fractions and its 63 ms time constant. The XL330 takes its own.
The armature then is J = tau_m kt ke / R at the highest rated point.

Position P Gain is KPP = P/128 PWM units per pulse of error (e-Manual); BAM measured the
XL330's firmware at half that gain (KP divisor 256, "manual mentions 128"), which the XL330
takes here. KPD = D/16 per pulse of change a control period and KPI = I/65536 per pulse of the
summed error; the e-Manual's older copy says "the constant in each equation includes sampling
time", and the period is not published: 1 ms is taken (Realtime Tick's unit). 885 PWM units
are 100 % duty (e-Manual, PWM Limit(36)).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

from bmpuppet.bus.motion_profile import rpm_to_ticks_per_s
from bmpuppet.errors import InputError

FULL_PWM = 885                 # PWM register units at 100 % duty (e-Manual, PWM Limit(36))
CONTROL_PERIOD_S = 0.001       # the firmware's loop period, taken: not published
OVERLOAD_SECONDS = 1.0         # output saturated and the shaft not gaining for this long -> overload
TICKS_PER_RAD = 4096 / (2 * math.pi)

# The published fit whose fractions the models without one take (BAM XL330 m1, see above).
BAM_XL330_COULOMB_FRACTION = 0.02056 / 0.52
BAM_XL330_VISCOUS_FRACTION = 0.007825 * (103 * 2 * math.pi / 60) / 0.52
BAM_XL330_TIME_CONSTANT_S = 0.001725 * 3.368 / 0.3029 ** 2


@dataclass(frozen=True)
class Rated:
    """One rated point of the e-Manual: volts, stall torque (N m), stall current (A), no-load rev/min."""

    volts: float
    stall_torque: float
    stall_current: float
    no_load_rpm: float


@dataclass(frozen=True)
class MotorSpec:
    """The e-Manual's rated points of one model (rising voltage), and how its firmware scales P
    and reports current."""

    name: str
    gear_ratio: float
    rated: tuple[Rated, ...]
    p_divisor: float             # KPP = P / p_divisor
    current_unit: float | None   # amperes per Present Current unit; None: the model reports Present Load
    source: str

    def at(self, volts: float) -> Rated:
        """The rated figures at `volts`: interpolated between rated points, in proportion beyond."""
        points = self.rated
        if volts <= points[0].volts:
            return _scaled(points[0], volts)
        for low, high in zip(points, points[1:]):
            if volts <= high.volts:
                f = (volts - low.volts) / (high.volts - low.volts)
                return Rated(volts, *(a + f * (b - a) for a, b in zip(
                    (low.stall_torque, low.stall_current, low.no_load_rpm),
                    (high.stall_torque, high.stall_current, high.no_load_rpm))))
        return _scaled(points[-1], volts)


def _scaled(point: Rated, volts: float) -> Rated:
    k = volts / point.volts
    return Rated(volts, point.stall_torque * k, point.stall_current * k, point.no_load_rpm * k)


@dataclass(frozen=True)
class MotorParams:
    """The constants the motor integrates with at one supply voltage, at the output shaft (SI units)."""

    spec: MotorSpec
    point: Rated                 # the e-Manual's figures at this voltage
    resistance: float            # ohm
    kt: float                    # N m / A
    ke: float                    # V s / rad
    coulomb: float               # N m
    viscous: float               # N m s / rad
    armature: float              # kg m^2

    @property
    def no_load_ticks_per_s(self) -> float:
        return rpm_to_ticks_per_s(self.point.no_load_rpm)


SPECS: dict[str, MotorSpec] = {
    "xl430-w250": MotorSpec(
        "xl430-w250", 258.5, (Rated(9.0, 1.0, 1.0, 47.0), Rated(11.1, 1.4, 1.3, 57.0), Rated(12.0, 1.5, 1.4, 61.0)),
        128.0, None,
        "https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/ (Specifications: gear ratio 258.5:1; "
        "stall torque 1.0 N m at 9 V 1.0 A, 1.4 at 11.1 V 1.3 A, 1.5 at 12 V 1.4 A; no-load speed 47, 57, 61 rev/min)"),
    "xm430-w350": MotorSpec(
        "xm430-w350", 353.5, (Rated(12.0, 4.1, 2.3, 46.0),), 128.0, 0.00269,
        "https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/ (Specifications: gear ratio 353.5:1; "
        "stall torque 4.1 N m at 12 V 2.3 A; no-load speed 46 rev/min; Present Current unit 2.69 mA)"),
    "xl330-m288": MotorSpec(
        "xl330-m288", 288.4,
        (Rated(3.7, 0.42, 1.11, 76.0), Rated(5.0, 0.52, 1.47, 103.0), Rated(6.0, 0.60, 1.74, 123.0)), 256.0, 0.001,
        "https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/ (Specifications: gear ratio 288.4:1; "
        "stall torque 0.42 N m at 3.7 V 1.11 A, 0.52 at 5 V 1.47 A, 0.60 at 6 V 1.74 A; no-load speed 76, 103, "
        "123 rev/min; Present Current unit 1 mA); P divisor 256 measured by Rhoban BAM"),
}


def derive(spec: MotorSpec, volts: float, coulomb_fraction: float = BAM_XL330_COULOMB_FRACTION,
           viscous_fraction: float = BAM_XL330_VISCOUS_FRACTION,
           time_constant: float = BAM_XL330_TIME_CONSTANT_S) -> MotorParams:
    """The motor constants at `volts` that reproduce `spec`'s stall torque, stall current and
    no-load speed there; friction and armature from the published fit's fractions at the highest
    rated point."""
    top = spec.rated[-1]
    top_w0 = top.no_load_rpm * 2 * math.pi / 60
    coulomb = coulomb_fraction * top.stall_torque
    viscous = viscous_fraction * top.stall_torque / top_w0
    top_r, top_kt, top_ke = _constants(top, coulomb, viscous)
    armature = time_constant * top_kt * top_ke / top_r
    point = spec.at(volts)
    resistance, kt, ke = _constants(point, coulomb, viscous)
    return MotorParams(spec, point, resistance, kt, ke, coulomb, viscous, armature)


def _constants(point: Rated, coulomb: float, viscous: float) -> tuple[float, float, float]:
    """(R, kt, ke) that meet a rated point with that friction."""
    w0 = point.no_load_rpm * 2 * math.pi / 60
    resistance = point.volts / point.stall_current
    kt = (point.stall_torque + coulomb) / point.stall_current
    ke = (point.volts - resistance * (coulomb + viscous * w0) / kt) / w0
    return resistance, kt, ke


@functools.lru_cache(maxsize=None)
def motor_params(model: str, volts: float) -> MotorParams:
    """The motor of `model` at `volts`; InputError names the known models."""
    try:
        spec = SPECS[model]
    except KeyError:
        raise InputError(f"no motor data for servo model {model!r}; known: {', '.join(SPECS)}") from None
    return derive(spec, volts)


def stall_torque(model: str, volts: float) -> float:
    """Newton-metres the motor holds at full duty with the shaft still, at `volts`."""
    p = motor_params(model, volts)
    return p.kt * volts / p.resistance - p.coulomb


def stiffness(model: str, volts: float, p_gain: int, params: MotorParams | None = None) -> float:
    """Newton-metres per radian the position controller pushes back with, below saturation
    (`params`: another motor of the model than the e-Manual's, `identified_params`)."""
    p = params or motor_params(model, volts)
    return p.kt * volts * (p_gain / p.spec.p_divisor) * TICKS_PER_RAD / (FULL_PWM * p.resistance)


def ramp_lag_seconds(model: str, volts: float, p_gain: int) -> float:
    """Seconds a shaft following a ramp at any speed below saturation stays behind it, friction's
    constant offset aside: the lag whose P torque meets back-EMF and viscous friction,
    (kt ke / R + b) / K with K the controller's stiffness (a shaft turning steadily at w lags w
    times this plus Coulomb's offset f_c / K)."""
    p = motor_params(model, volts)
    return (p.kt * p.ke / p.resistance + p.viscous) / stiffness(model, volts, p_gain)


def velocity_feedforward(model: str, volts: float) -> float:
    """The Feedforward 1st Gain whose term alone gives a shaft turning at the reference's speed
    the duty that meets its back-EMF and viscous friction, so the P term need not build a lag to
    supply it (e-Manual, Feedforward 1st Gain(90): FF1/4 PWM units per pulse the profile's
    reference moves in a control period, as bus.motor applies it)."""
    p = motor_params(model, volts)
    volts_per_tick_per_s = (p.ke + p.resistance * p.viscous / p.kt) / TICKS_PER_RAD
    return 4 * volts_per_tick_per_s * FULL_PWM / volts / CONTROL_PERIOD_S


def identified_params(model: str, volts: float, p_gain: int, time_constant_s: float,
                      top_speed_dps: float) -> MotorParams:
    """The motor of `model` at `volts` that lags a ramp by at least `time_constant_s` under
    Position P Gain `p_gain` and turns at most `top_speed_dps` with no load: what `identify`
    measured on a servo, so that an emulated joint is never kinder than the one measured.

    Only the back-EMF constant ke moves; the winding, the torque constant (so the stall torque,
    which nothing measured), the friction and the armature stay the model's. Under the controller
    the two figures are nearly one: a ramp lags (ke + b R / kt) / (V g) seconds and the no-load
    speed is (V - R f_c / kt) / (ke + b R / kt), with g the duty a radian of error asks for, so
    their product is fixed by friction alone and solving for both would amplify each figure's
    fit error many times. ke is therefore the larger of the two that give each figure: the
    measured lag and a top speed no higher than measured, or a slower top speed and the
    measured lag exceeded, whichever the measurement says is the weaker servo."""
    p = motor_params(model, volts)
    ratio = p.resistance / p.kt
    duty_per_rad = (p_gain / p.spec.p_divisor) * TICKS_PER_RAD / FULL_PWM
    top = math.radians(top_speed_dps)
    for_lag = time_constant_s * volts * duty_per_rad - p.viscous * ratio
    for_speed = (volts - ratio * p.coulomb) / top - p.viscous * ratio
    return replace(p, ke=max(for_lag, for_speed))


def top_speed_dps(p: MotorParams, volts: float) -> float:
    """Degrees a second motor `p` turns at full duty with no load, from its equations (for an
    identified motor at most the top speed measured, identified_params)."""
    ratio = p.resistance / p.kt
    return math.degrees((volts - ratio * p.coulomb) / (p.ke + p.viscous * ratio))
