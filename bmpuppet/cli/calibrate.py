"""`bmpuppet calibrate` (guided session at the puppet), `identify`, `check-calibration` and `draw-puppet`.

The prompts and printing live here; the sessions themselves are
`bmpuppet.puppet.calibration_session.calibrate_session`, driven through `ask` and `tell`, and
`bmpuppet.puppet.identify_session.identify_session`, stopped by a key or a signal.
"""

from __future__ import annotations

import argparse
import select
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bmpuppet.bus.base import ServoBus
    from bmpuppet.puppet.calibration import Calibration
    from bmpuppet.puppet.identified import Identified
    from bmpuppet.puppet.identify_session import Clocked

from bmpuppet.control.tracking import DEFAULT_MAX_TRACKING_DEG
from bmpuppet.errors import BmpuppetError, InputError, OverwriteError
from bmpuppet.markers import JOINT_NAMES

DEFAULT_BAUD = 1_000_000
DEFAULT_MODEL = "xl430-w250"
LAPS = 4                # a gait cycle tiled this often: a tracking forecast's first second is its warm-up


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add calibrate, check-calibration and draw-puppet."""
    cal = subparsers.add_parser(
        "calibrate", help="guided calibration of a puppet: zero pose, directions, limits",
        description="Torque off; you pose the neutral pose (its positions become the zero ticks); each "
                    "joint moves +10 degrees for you to confirm or flip; limits are typed or taken "
                    "from poses you hold by hand. Answer q to any prompt to quit without writing.")
    cal.add_argument("--port", required=True, help="serial device, e.g. /dev/ttyUSB0 (or a `bmpuppet emulate` pty)")
    cal.add_argument("-o", "--output", required=True, help="calibration file to write (YAML)")
    cal.add_argument("--baud", type=int, help=f"bus baud rate (default: from --from, else {DEFAULT_BAUD})")
    cal.add_argument("--model", help=f"servo model (default: from --from, else {DEFAULT_MODEL})")
    cal.add_argument("--from", dest="start", metavar="YAML",
                     help="start from this calibration: its IDs, directions, limits, speeds, rest pose, "
                          "segments (default: the example puppet's)")
    cal.add_argument("--force", action="store_true", help="replace --output if it exists")
    cal.set_defaults(handler=_calibrate)

    ident = subparsers.add_parser(
        "identify", help="measure each joint's time constant, top speed and sag on the puppet itself",
        description="Torque on where the servos stand (bus watchdog armed), the puppet slowly to its rest pose, "
                    "then each joint in turn: a slow chirp (ramps back and forth 30 degrees either side of a "
                    "pose flexed 45 degrees, inside its limits) and a step up and down; the fitted figures "
                    "and their fit errors go into the calibration's identified section. Any key or Ctrl-C "
                    "stops: torque off, nothing written. Exit 1 when some joint could not be fitted (it is "
                    "named with the reason; the others are written).")
    where = ident.add_mutually_exclusive_group(required=True)
    where.add_argument("--port", help="serial device, e.g. /dev/ttyUSB0 (or a `bmpuppet emulate` pty)")
    where.add_argument("--mock", action="store_true",
                       help="the emulated chain, in-process on a virtual clock, loaded with the calibration's masses")
    ident.add_argument("--calibration", metavar="YAML", help="the puppet's calibration (default: the example puppet)")
    ident.add_argument("-o", "--output", required=True, help="calibration file to write, with the identified section")
    ident.add_argument("--voltage", type=float,
                       help="volts at the servos while measuring (default: the calibration's supply_voltage); "
                            "with --mock the emulated chain's supply")
    ident.add_argument("--force", action="store_true", help="replace --output if it exists")
    ident.set_defaults(handler=_identify)

    check = subparsers.add_parser("check-calibration", help="validate a calibration file and summarise it")
    check.add_argument("calibration", help="calibration file (YAML)")
    check.add_argument("--gaits", nargs="?", const="default", metavar="NPZ",
                       help="also show each gait's joint ranges, peak speeds against max_speed_dps and the tempo "
                            "at which it fits (exit 1 when a range leaves the limits or the tempo would be "
                            "below 0.25); without NPZ the shipped gait set")
    check.add_argument("--max-tracking-deg", type=float, default=DEFAULT_MAX_TRACKING_DEG, metavar="DEG",
                       help="with --gaits: the tracking bound auto tempo keeps each gait's predicted tracking p99 "
                            f"within, as in run (default {DEFAULT_MAX_TRACKING_DEG:g})")
    check.set_defaults(handler=_check)

    draw = subparsers.add_parser("draw-puppet", help="PNG drawing of a puppet: joints, servo IDs, positive directions")
    draw.add_argument("calibration", nargs="?", help="calibration file (default: the example puppet)")
    draw.add_argument("-o", "--output", required=True, help="PNG file to write")
    draw.add_argument("--force", action="store_true", help="replace --output if it exists")
    draw.set_defaults(handler=_draw)


def open_bus(port: str, baud: int):
    """The real Dynamixel bus on `port` (a seam the tests replace with the emulated chain)."""
    from bmpuppet.bus.dynamixel import DynamixelBus
    return DynamixelBus(port, baud)


class SessionSignalled(BmpuppetError):
    """SIGTERM or SIGHUP ended the guided session; its finally has switched torque off."""


@contextmanager
def _signals_end_the_session() -> Iterator[None]:
    """SIGTERM and SIGHUP raise SessionSignalled, so the session's torque off runs, as for
    Ctrl-C (KeyboardInterrupt), instead of the process dying with a servo powered. Ctrl-C raises
    KeyboardInterrupt even where SIGINT came in ignored (a job a script started with &, which
    Python then leaves ignored), as it stops `run`: a session that holds a servo's torque on must
    end when asked."""
    def stop(signum: int, frame: FrameType | None) -> None:
        error = SessionSignalled(f"{signal.Signals(signum).name} received; torque is off and nothing was written")
        error.exit_code = 128 + signum
        raise error
    handlers = {signal.SIGTERM: stop, signal.SIGHUP: stop, signal.SIGINT: signal.default_int_handler}
    previous = {sig: signal.signal(sig, handler) for sig, handler in handlers.items()}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _ask(prompt: str) -> str:
    try:
        return input(prompt)
    except EOFError:
        return "q"


def _calibrate(args: argparse.Namespace) -> int:
    from bmpuppet.puppet.calibration import load_calibration, save_calibration
    from bmpuppet.puppet.calibration_session import calibrate_session
    if Path(args.output).exists() and not args.force:
        raise OverwriteError(f"{args.output} exists; pass --force to replace it")
    start = load_calibration(args.start) if args.start else None
    baud = args.baud or (start.baud if start else DEFAULT_BAUD)
    model = (args.model or (start.model if start else DEFAULT_MODEL)).lower()
    with _signals_end_the_session(), open_bus(args.port, baud) as bus:
        for warning in bus.warnings:
            print(f"warning: {warning}")
        cal = calibrate_session(bus, ask=_ask, tell=print, port=args.port, baud=baud, model=model, start=start)
    save_calibration(cal, args.output, overwrite=args.force)
    print(f"wrote {args.output}; check it with: bmpuppet check-calibration {args.output}")
    return 0


def _identify_bus(args: argparse.Namespace, cal: Calibration, volts: float) -> tuple[ServoBus, Clocked]:
    """The bus of `identify` and the clock it runs on: the port on the wall clock, or the emulated
    chain (loaded with the calibration's masses, at `volts`, its servos the identified ones where
    the calibration has them at that supply) on a virtual clock."""
    from bmpuppet.puppet.identify_session import Clocked
    if not args.mock:
        return open_bus(args.port, cal.baud), Clocked()
    from dataclasses import replace

    from bmpuppet.bus.emulated_port import open_emulated_bus
    from bmpuppet.control.loop import VirtualClock
    from bmpuppet.puppet.joint_loads import load_model
    from bmpuppet.puppet.servo_figures import servo_figures
    clock = VirtualClock()
    at_volts = replace(cal, supply_voltage=volts)
    bus, _ = open_emulated_bus(cal.servo_ids, cal.model, cal.baud, clock=clock.now, voltage=volts, load=load_model(cal),
                               follower=servo_figures(at_volts).followers(at_volts))
    return bus, Clocked(clock.now, clock.advance)


@contextmanager
def _any_key_stops() -> Iterator[Callable[[], bool]]:
    """Whether a key was pressed, asked at every sample: on a terminal in cbreak mode (restored
    after), else never (a script's stdin; signals still stop it)."""
    if not sys.stdin.isatty():
        yield lambda: False
        return
    from bmpuppet.control.keyboard import TerminalKeys
    fd = sys.stdin.fileno()
    with TerminalKeys(fd):
        print("press any key to stop: torque goes off and nothing is written")
        yield lambda: bool(select.select([fd], [], [], 0)[0])


def _identify(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from bmpuppet.assets import EXAMPLE_CALIBRATION
    from bmpuppet.puppet.calibration import load_calibration, save_calibration
    from bmpuppet.puppet.identify_session import identify_session
    from bmpuppet.puppet.servo_limits import voltage_problem
    if Path(args.output).exists() and not args.force:
        raise OverwriteError(f"{args.output} exists; pass --force to replace it")
    cal = load_calibration(args.calibration or EXAMPLE_CALIBRATION)
    volts = cal.supply_voltage if args.voltage is None else args.voltage
    problem = voltage_problem(cal.model, volts)
    if problem:
        raise InputError(problem)
    bus, clock = _identify_bus(args, cal, volts)
    with _signals_end_the_session(), bus, _any_key_stops() as stop:
        for warning in bus.warnings:
            print(f"warning: {warning}")
        identified = identify_session(bus, cal, tell=print, voltage=volts, clock=clock, stop_requested=stop)
    save_calibration(replace(cal, identified=identified), args.output, overwrite=args.force)
    for line in identified_lines(identified):
        print(line)
    print(f"wrote {args.output}")
    return 1 if identified.failed else 0


def identified_lines(identified: Identified) -> list[str]:
    """The figures as the terminal shows them, one joint a line, then each joint not fitted."""
    lines = [f"identified on {identified.model} at {identified.supply_voltage:g} V (figure +- fit error):"]
    for name, f in identified.joints.items():
        lag = f.time_constant
        lines.append(f"  {name:<10} time constant {lag.value * 1e3:.1f} +- {lag.error * 1e3:.1f} ms"
                     f"  top speed {f.top_speed.value:.0f} +- {f.top_speed.error:.0f} deg/s"
                     f"  sag {f.sag.value:+.2f} +- {f.sag.error:.2f} deg at {f.pose_deg:g} deg")
    lines += [f"  {name:<10} not fitted: {reason}" for name, reason in identified.failed.items()]
    return lines


def _check(args: argparse.Namespace) -> int:
    from bmpuppet.puppet.calibration import load_calibration
    cal = load_calibration(args.calibration)
    print(f"{args.calibration}: ok: {len(cal.joints)} x {cal.model} at {cal.supply_voltage:g} V on {cal.port} "
          f"at {cal.baud} baud")
    low, high = cal.position_limits()
    for name, joint in cal.joints.items():
        print(f"  {name:<10} id {joint.servo_id:>3}  zero {joint.zero_ticks:>4}  direction {joint.direction:+d}  "
              f"{joint.min_deg:g}..{joint.max_deg:g} deg (ticks {low[joint.servo_id]}..{high[joint.servo_id]})  "
              f"max {joint.max_speed_dps:g} deg/s")
    print("  masses: " + ("; ".join(cal.masses.lines()) if cal.masses else
                          "none given: the emulated joints carry no weight (add a masses section)"))
    return _check_gaits(cal, args.gaits, args.max_tracking_deg) if args.gaits else 0


def _check_gaits(cal: Calibration, which: str, max_tracking_deg: float) -> int:
    import numpy as np

    from bmpuppet.assets import DEFAULT_GAITSET
    from bmpuppet.control.lead import choose_lead
    from bmpuppet.control.tempo import Tempo
    from bmpuppet.control.tracking_forecast import TrackingForecast
    from bmpuppet.motion.gaitset import load_gaitset
    from bmpuppet.puppet.gait_fit import MIN_TEMPO, fit_tempo, range_misfits
    from bmpuppet.puppet.gait_load import advised_torque, peak_torques, torque_misfits
    from bmpuppet.puppet.kinematics import cycle_ranges, joint_angles
    from bmpuppet.puppet.servo_figures import servo_figures
    if not max_tracking_deg > 0:
        raise InputError(f"--max-tracking-deg must be above 0, got {max_tracking_deg:g}")
    gaitset = load_gaitset(DEFAULT_GAITSET if which == "default" else which)
    figures = servo_figures(cal)
    limits = figures.speed_limits(cal)
    lead = choose_lead(cal, None, "motor", gaitset.fps, figures)
    forecast = TrackingForecast(cal, figures, lead, gaitset.fps)
    auto = Tempo(None, np.array(list(limits.values())), gaitset.fps, forecast, max_tracking_deg)
    print(figures.describe())
    print(f"tempo auto with the {lead.describe()}, predicted tracking p99 within --max-tracking-deg "
          f"{max_tracking_deg:g}:")
    fits = True
    for gait, cycle in gaitset.cycles.items():
        ranges = cycle_ranges(cycle, gaitset.fps)
        fit = fit_tempo(limits, {name: r.top_speed_dps for name, r in ranges.items()})
        print(f"{gait}: " + "  ".join(f"{name} {r.low:.1f}..{r.high:.1f}" for name, r in ranges.items()))
        print("  peak deg/s at tempo 1 / limit: " + "  ".join(
            f"{name} {r.top_speed_dps:.0f}/{limits[name]:g}" for name, r in ranges.items()))
        slowest = f", set by {fit.joint}" if fit.joint else ""
        print(f"  fits the speed limits at tempo {fit.tempo:.2f}{slowest}")
        angles = joint_angles(cycle)
        laps = np.tile(angles, (LAPS, 1))
        choice = auto.choose(laps)
        print(f"  tempo auto {choice.tempo:.2f}: {choice.reasons()}")
        p99 = forecast.p99(laps, choice.tempo)
        print(f"  predicted tracking p99 deg at {choice.tempo:.2f}: " + "  ".join(
            f"{name} {value:.1f}" for name, value in zip(JOINT_NAMES, p99)))
        torques = peak_torques(cal, angles, gaitset.fps, min(choice.tempo, 1.0))
        if torques:
            print(f"  at that tempo, peak torque N m / {advised_torque(cal):.2f} advised: " + "  ".join(
                f"{name} {torque:.2f}" for name, torque in torques.items()))
        problems = range_misfits(cal, ranges) + torque_misfits(cal, gait, torques)
        if choice.tempo < MIN_TEMPO:
            joint = fit.joint if fit.tempo <= choice.tempo else choice.tracking.joint
            problems.append(f"{joint} needs tempo {choice.tempo:.2f}, below {MIN_TEMPO}: raise its max_speed_dps "
                            "(a faster servo or a higher supply voltage), or allow more --max-tracking-deg")
        if choice.tracking is not None and choice.tracking.out_of_reach:
            problems.append(f"{choice.tracking.joint}'s predicted tracking p99 stays above --max-tracking-deg "
                            f"{max_tracking_deg:g} at any tempo (its sag and friction): a run warns of it all "
                            "through; allow more, or lighten the limb")
        for problem in problems:
            fits = False
            print(f"  does not fit: {problem}")
    print("every gait fits the limits, each at the tempo shown" if fits
          else "some gaits would be clamped or need too low a tempo")
    return 0 if fits else 1


def _draw(args: argparse.Namespace) -> int:
    from bmpuppet.assets import EXAMPLE_CALIBRATION
    from bmpuppet.puppet.calibration import load_calibration
    from bmpuppet.render.puppet import save_puppet_png
    save_puppet_png(load_calibration(args.calibration or EXAMPLE_CALIBRATION), args.output, overwrite=args.force)
    print(f"wrote {args.output}")
    return 0
