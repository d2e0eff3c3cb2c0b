"""A whole run of the puppet, as `bmpuppet run` and `replay` do it: wiring, not logic.

Loads the calibration and the model, opens the bus (a serial port, or the emulated chain
in-process for --mock), starts safely, runs the tick loop with live commands, recording and
display, and always stops safely: the stop move, torque off and closing the port sit in
finally blocks, so every way out (q, a signal, a bus fault, a bug) goes through them.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType, TracebackType
from typing import TYPE_CHECKING

import numpy as np

from bmpuppet.assets import DEFAULT_MODEL, EXAMPLE_CALIBRATION
from bmpuppet.bus.base import ServoBus
from bmpuppet.bus.fault_plan import FaultPlan
from bmpuppet.puppet.calibration import DEG_PER_TICK, Calibration, TickMapper, load_calibration
from bmpuppet.errors import InputError
from bmpuppet.control.commands import CommandInput, Quit
from bmpuppet.puppet.kinematics import AngleTracker
from bmpuppet.puppet.servo_figures import servo_figures
from bmpuppet.control.loop import FPS, Clock, PoseSource, RealClock, Scheduler, Telemetry, TickWork, VirtualClock
from bmpuppet.control.observers import BusWatch, Findings, Observer
from bmpuppet.control.run_state import RunState, run_ticks
from bmpuppet.network.oscillator import Oscillator
from bmpuppet.control.reconnect import Reconnector
from bmpuppet.control.recording import Recorder, RecordingSource, check_recording, read_recording
from bmpuppet.control.safety import WATCHDOG_MS, rest_goals, safe_start, safe_stop
from bmpuppet.schedule import ScheduleEntry, check_gaits, parse_schedule
from bmpuppet.control.steering import OscillatorSource, Steering
from bmpuppet.control.lead import Lead, choose_lead, meant_goal
from bmpuppet.control.tempo import Tempo, check_tempo
from bmpuppet.control.tracking_forecast import TrackingForecast
from bmpuppet.control.tracking import DEFAULT_MAX_TRACKING_DEG, GoalSpeeds, TrackingError, TrackingMonitor
from bmpuppet.stops import Stop, StopCause

if TYPE_CHECKING:
    from bmpuppet.bus.emulator import EmulatedChain

CLOCKS = ("real", "virtual")
Notify = Callable[[str], None]


@dataclass(frozen=True)
class BusOptions:
    """Where the servos are and how the loop talks to them."""

    calibration: Path = EXAMPLE_CALIBRATION
    port: str | None = None          # None: the calibration's port (unless mock)
    mock: bool = False               # the emulated chain, in-process
    baud: int | None = None          # None: the calibration's baud
    clock: str = "real"
    feedback_every: int = 2
    max_bus_failures: int = 5
    max_tracking_deg: float = DEFAULT_MAX_TRACKING_DEG
    reconnect: float | None = None   # seconds to wait for a lost port or silent servos to come back
    faults: FaultPlan | None = None  # injected into the mock chain
    dynamics: str = "motor"          # what moves the mock chain's shafts (bmpuppet.bus.follower)


@dataclass(frozen=True)
class RunOptions:
    """What `bmpuppet run` does: which model, which gaits when, for how long, recorded where."""

    bus: BusOptions = field(default_factory=BusOptions)
    model: Path = DEFAULT_MODEL
    gait: str | None = None
    schedule: str | None = None
    seconds: float | None = None
    filter_passes: int = 2
    record: Path | None = None
    force: bool = False
    tempo: float | None = None       # network frames a tick; None: auto (control.tempo)
    lead_ms: float | None = None     # goals sent this far ahead; None: auto (control.lead), 0: off


@dataclass
class RunSummary:
    """How a run ended and what it measured."""

    stop: Stop
    telemetry: Telemetry
    stop_problems: list[str]
    recorded: Path | None = None
    warnings: list[str] = field(default_factory=list)   # setup problems (the run's own are in telemetry.warnings)
    chain_state: str | None = None                      # --mock: the emulated servos after the stop
    tracking: TrackingMonitor | None = None
    tempo: Tempo | None = None
    lead: Lead | None = None
    servo_figures: str | None = None                    # whose figures the lead and the tempo rest on
    goal_speeds: GoalSpeeds | None = None
    rate: float = FPS                                   # ticks a second, for the times in the summary

    @property
    def exit_code(self) -> int:
        return self.stop.cause.exit_code

    def lines(self) -> list[str]:
        """The summary as a few sentences for the terminal."""
        t = self.telemetry
        lines = [
            f"stopped: {self.stop.message}",
            f"{t.ticks} ticks, {t.skipped} deadlines skipped; lateness p50 {t.lateness.percentile(50):.2f} ms, "
            f"p99 {t.lateness.percentile(99):.2f} ms, max {t.lateness.max:.2f} ms; "
            f"compute p99 {t.compute.percentile(99):.2f} ms; bus p99 {t.bus.percentile(99):.2f} ms; "
            f"observers p99 {t.observe.percentile(99):.2f} ms",
            f"{t.bus_errors} ticks with bus errors; {t.clamps} clamps (a joint's goal kept within the "
            f"calibration's limits on a tick) and {t.caps} speed caps (a joint held back to its max_speed_dps on "
            "a tick).",
        ]
        played = played_sentence(t, self.rate)
        if played:
            lines.append(played)
        if t.reconnects:
            lines.append(f"reconnected {t.reconnects} time{'s' if t.reconnects > 1 else ''} "
                         f"after {t.outage_s:.1f} s of outage in all")
        lines += t.warnings.summary(t.warnings.t)
        if self.tracking is not None:
            lines += self.tracking.lines()
        if self.goal_speeds is not None:
            lines.append(self.goal_speeds.line())
        if self.tempo is not None:
            lines.append(tempo_sentence(self.tempo))
            lines += [f"  {label} {choice.tempo:.2f}: {choice.reasons()}"
                      for label, choice in self.tempo.choices.items()]
        if self.lead is not None:
            lines.append(self.lead.sentence())
        if self.servo_figures is not None:
            lines.append(self.servo_figures[0].upper() + self.servo_figures[1:] + ".")
        lines += [f"stop: {problem}" for problem in self.stop_problems]
        if self.chain_state is not None:
            lines.append(self.chain_state)
        if self.recorded is not None:
            lines.append(f"recorded {t.ticks} ticks to {self.recorded}")
        return lines


def played_sentence(telemetry: Telemetry, rate: float) -> str:
    """`Played walk_a for 4.0 s, walk_a 90% + walk_b 10% for 0.5 s; held for 1.0 s.` ('' before a tick)."""
    parts = [f"{label} for {ticks / rate:.1f} s" for label, ticks in telemetry.played.items()]
    if parts:
        parts[0] = f"Played {parts[0]}"
    if telemetry.held_ticks:
        parts.append(f"{'held' if parts else 'Held'} for {telemetry.held_ticks / rate:.1f} s")
    return ", ".join(parts) + "." if parts else ""


def tempo_sentence(tempo: Tempo) -> str:
    """How the tempo ended and what auto chose for each gait, and how to get back to auto."""
    chosen = ", ".join(f"{label} {value:.2f}" for label, value in tempo.targets.items())
    chose = f"; auto chose {chosen}" if chosen else ""
    if tempo.auto:
        return f"Tempo auto, {tempo.value:.2f} at the end{chose}."
    return (f"Tempo fixed at {tempo.value:.2f} at the end{chose}; the key a or the stdin line 'tempo auto' goes "
            "back to auto while running, --tempo auto (the default) from the start.")


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP ask the loop to stop (safely) instead of killing it mid-write.

    Installed only in the main thread (where Python delivers signals); the previous handlers
    come back on exit. A second signal during the stop move is ignored, so the puppet is
    always brought to rest with torque off.
    """

    _CAUSES = {signal.SIGINT: StopCause.INTERRUPTED, signal.SIGTERM: StopCause.TERMINATED,
               signal.SIGHUP: StopCause.HANGUP}

    def __init__(self) -> None:
        self.stop: Stop | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in self._CAUSES:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.stop is None:
            self.stop = Stop(self._CAUSES[signum], f"{signal.Signals(signum).name} received")


def make_clock(name: str) -> Clock:
    """The clock called `name` in --clock."""
    if name not in CLOCKS:
        raise InputError(f"unknown clock {name!r}; use one of {', '.join(CLOCKS)}")
    return VirtualClock() if name == "virtual" else RealClock()


def open_bus(options: BusOptions, cal: Calibration, clock: Clock) -> tuple[ServoBus, EmulatedChain | None]:
    """The emulated chain for mock (on the loop's clock), else the Dynamixel backend on a port;
    returns the bus and, for mock, the chain behind it."""
    baud = options.baud or cal.baud
    if options.mock:
        from bmpuppet.bus.emulated_port import open_emulated_bus
        from bmpuppet.bus.dynamics import follower_factory
        from bmpuppet.puppet.joint_loads import load_model
        motor = options.dynamics == "motor"
        load = load_model(cal) if motor else None
        follower = servo_figures(cal).followers(cal) if motor else follower_factory(options.dynamics)
        return open_emulated_bus(cal.servo_ids, cal.model, baud, clock=clock.now, voltage=cal.supply_voltage,
                                 faults=options.faults, follower=follower, load=load)
    from bmpuppet.bus.dynamixel import DynamixelBus
    return DynamixelBus(options.port or cal.port, baud), None


def chain_after_stop(chain: EmulatedChain, cal: Calibration) -> str:
    """What the emulated servos show after the safe stop: torque and distance from rest."""
    rest = rest_goals(cal)
    powered = [sid for sid in cal.servo_ids if chain.servo(sid).torque_enabled]
    off_rest = max(abs(chain.servo(sid).present_position - rest[sid]) for sid in cal.servo_ids)
    torque = f"torque on at servos {powered}" if powered else f"torque off on all {len(rest)} servos"
    where = ("every servo at the rest pose" if off_rest == 0 else
             f"every servo within {off_rest} tick{'s' if off_rest > 1 else ''} ({off_rest * DEG_PER_TICK:.1f} deg) "
             "of the rest pose")
    return f"The emulated chain after the stop: {torque}, {where}."


def _drive(options: BusOptions, cal: Calibration, source: PoseSource, first_angles: np.ndarray,
           commands: CommandInput, observers: list[Observer], ticks: int | None,
           rate: float, notify: Notify | None = None, feedforward_1st: int = 0) -> RunSummary:
    """Safe start, the tick loop, safe stop, for any pose source; the servos get
    `feedforward_1st` as their Feedforward 1st Gain (the lead's, control.lead)."""
    clock = make_clock(options.clock)
    scheduler = Scheduler(clock, rate)
    mapper = TickMapper(cal, rate)
    first_goals = TickMapper(cal, rate)(first_angles)
    state = RunState(first_goals, mapper)
    monitor = TrackingMonitor(options.max_tracking_deg, window_ticks=round(rate))
    speeds = GoalSpeeds(cal, rate)

    def check() -> Stop | None:
        asked: Quit | None = None
        for command in commands.poll():
            if isinstance(command, Quit):
                asked = asked or command
            else:
                source.apply(command)
        if signals.stop is not None:
            return signals.stop
        if asked is not None:
            return Stop(StopCause.QUIT, f"quit from {asked.origin}")
        if source.finished:
            return Stop(StopCause.FINISHED, "the recording ended")
        return None

    watchdog = WATCHDOG_MS / 1000.0
    watchers: list[Observer] = [BusWatch(options.max_bus_failures, watchdog), monitor.observe, speeds.observe,
                                *observers]
    bus, chain = open_bus(options, cal, clock)
    with StopSignals() as signals, bus:
        warnings = bus.warnings
        state.found(Findings(warnings=tuple(warnings)))    # one-offs: shown and printed as the run starts
        safe_start(bus, cal, first_goals, scheduler, feedforward_1st)
        state.start()
        try:
            work = TickWork(source, AngleTracker(), mapper, bus, cal.servo_ids,
                            feedback_every=options.feedback_every, tracking=TrackingError(cal), meant=meant_goal(cal))
            recover = None
            if options.reconnect is not None:
                recover = Reconnector(bus, cal, clock, rate, options.reconnect, check=check, notify=notify,
                                      feedforward_1st=feedforward_1st)
            stop = run_ticks(scheduler, work, state, ticks=ticks, max_gap=watchdog, check=check, observers=watchers,
                             recover=recover)
        finally:
            problems = safe_stop(bus, cal, state.last_goals, scheduler)
    summary = RunSummary(stop, state.telemetry, problems, warnings=warnings, tracking=monitor, goal_speeds=speeds,
                         rate=rate)
    if chain is not None:
        summary.chain_state = chain_after_stop(chain, cal)
    return summary


def _check_loop_options(options: BusOptions) -> None:
    if options.feedback_every < 1:
        raise InputError(f"--feedback-every must be at least 1, got {options.feedback_every}")
    if options.max_bus_failures < 1:
        raise InputError(f"--max-bus-failures must be at least 1, got {options.max_bus_failures}")
    if not options.max_tracking_deg > 0:
        raise InputError(f"--max-tracking-deg must be above 0, got {options.max_tracking_deg:g}")
    if options.reconnect is not None and not options.reconnect > 0:
        raise InputError(f"--reconnect must be above 0 seconds, got {options.reconnect:g}")
    if options.dynamics != BusOptions.dynamics and not options.mock:
        raise InputError("--dynamics sets the emulated servos of --mock; for a port, give it to `bmpuppet emulate`")
    if options.faults is not None and not options.mock:
        raise InputError("fault options (--drop, --vanish, ...) inject into --mock only; for a port, give them "
                         "to `bmpuppet emulate`")
    make_clock(options.clock)
    if options.clock == "virtual" and not options.mock:
        raise InputError("--clock virtual runs only with --mock (real servos move in real time)")


def _schedule(options: RunOptions, gait_names: tuple[str, ...]) -> tuple[ScheduleEntry, ...]:
    if options.schedule is not None and options.gait is not None:
        raise InputError("give --gait or --schedule, not both")
    if options.schedule is not None:
        entries = parse_schedule(options.schedule)
    else:
        entries = (ScheduleEntry(0, ((options.gait or gait_names[0], 1.0),)),)
    check_gaits(entries, gait_names)
    return entries


def run_puppet(options: RunOptions, commands: CommandInput,
               observers: list[Observer] | None = None, notify: Notify | None = None) -> RunSummary:
    """Drive the puppet from the oscillator until --seconds, q, a signal or a fault; always
    end with the safe stop. Bad options raise InputError before anything moves."""
    _check_loop_options(options.bus)
    if options.seconds is not None and not options.seconds > 0:
        raise InputError(f"--seconds must be above 0, got {options.seconds:g}")
    cal = load_calibration(options.bus.calibration)
    oscillator = Oscillator.from_file(options.model, options.filter_passes)
    steering = Steering(oscillator.gait_names, _schedule(options, oscillator.gait_names), options.filter_passes)
    rate = oscillator.model.fps
    figures = servo_figures(cal)
    limits = np.array(list(figures.speed_limits(cal).values()))
    lead = choose_lead(cal, options.lead_ms, options.bus.dynamics, rate, figures)
    motor = options.bus.dynamics == "motor"
    forecast = TrackingForecast(cal, figures, lead, rate) if motor else None
    tempo = Tempo(None if options.tempo is None else check_tempo(options.tempo), limits, rate, forecast,
                  options.bus.max_tracking_deg)
    source = OscillatorSource(oscillator, steering, tempo, lead)
    ticks = None if options.seconds is None else int(round(options.seconds * rate))
    first_angles = AngleTracker()(source.first_markers())
    with ExitStack() as stack:
        recorder = None
        watchers = list(observers or [])
        if options.record is not None:
            recorder = stack.enter_context(Recorder(options.record, overwrite=options.force))
            watchers.insert(0, lambda record, totals: recorder.write(record))
        summary = _drive(options.bus, cal, source, first_angles, commands, watchers, ticks, rate, notify,
                         lead.feedforward_1st)
    summary.recorded = options.record
    summary.tempo = tempo
    summary.lead = lead
    summary.servo_figures = figures.describe()
    return summary


def replay(path: Path, options: BusOptions, commands: CommandInput,
           observers: list[Observer] | None = None, rate: float = FPS, notify: Notify | None = None) -> RunSummary:
    """Play a recording's joint angles back to the servos at `rate`, with the same safe start
    and stop as a run; the whole file is validated before anything moves."""
    _check_loop_options(options)
    check_recording(path)
    cal = load_calibration(options.calibration)
    source = RecordingSource(read_recording(path))
    return _drive(options, cal, source, source.first_angles(), commands, list(observers or []), None, rate,
                  notify)
