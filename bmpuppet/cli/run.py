"""`bmpuppet run`, `replay` and `bench`: the 24 Hz loop on servos or the emulated chain.

The handlers build options from the arguments, open the live input (keys or stdin lines),
attach the display, call one library function and print its summary; the exit code says why
the run stopped (bmpuppet.stops).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, TextIO

from bmpuppet.assets import DEFAULT_GAITSET, DEFAULT_MODEL, EXAMPLE_CALIBRATION
from bmpuppet.cli.remote import RemoteControl, remote_arguments
from bmpuppet.cli.servos import dynamics_argument, fault_arguments, faults_from
from bmpuppet.errors import BmpuppetError, InputError, OverwriteError

if TYPE_CHECKING:
    from bmpuppet.control.commands import NoCommands
    from bmpuppet.control.keyboard import LineCommands, TerminalKeys
    from bmpuppet.control.loop import Telemetry, TickRecord
    from bmpuppet.control.session import BusOptions, RunSummary
    from bmpuppet.control.warnings import WarningEvent

DISPLAY_HZ = 12.0        # live view refreshes; at least 8 a second
STATUS_SECONDS = 1.0     # --no-display status line period
FIGURE_COLUMNS = 28      # each figure's width in characters (2 braille dots each), when it fits
FIGURE_ROWS = 16         # its height (4 dots each)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add run, replay and bench."""
    run = subparsers.add_parser(
        "run", help="drive the puppet (or the emulated chain) from the oscillator at 24 Hz",
        description="Drive the puppet at 24 ticks per second. Keys: 1-9 gait, + (or =) / - blend, [/] tempo "
                    "-/+ 0.1, a auto tempo, f filter passes, space hold, q or Esc quit. Without a terminal, stdin "
                    "lines are commands (a gait name, 'blend walk_a:0.5+run:0.5', 'tempo 0.5', 'tempo auto', "
                    "'filter 1', 'hold', 'hold on', 'hold off', 'stop' or 'quit').")
    _bus_arguments(run)
    run.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="trained model (default: the shipped one)")
    run.add_argument("--gait", help="gait to run (default: the model's first)")
    run.add_argument("--schedule", help="gait schedule, e.g. walk_a@0,run@96,walk_b@192 (frames at 24/s)")
    run.add_argument("--seconds", type=float, help="stop after this long (default: until q)")
    run.add_argument("--filter-passes", type=int, choices=(0, 1, 2), default=2,
                     help="transition filter passes (default 2)")
    run.add_argument("--tempo", default="auto", metavar="auto|T",
                     help="network frames played per tick: auto (default) plays each gait at the largest tempo "
                          "up to 1 at which every joint keeps within its max_speed_dps; a number 0.1-1 fixes it")
    run.add_argument("--lead", default="auto", metavar="auto|off|MS",
                     help="send each joint's goal ahead of the motion by its servo's lag: auto (default) from "
                          "each servo's model, off, or a number of milliseconds for every joint")
    run.add_argument("--record", type=Path, metavar="FILE.jsonl", help="record every tick as JSON lines")
    run.add_argument("--force", action="store_true", help="replace an existing --record file")
    remote_arguments(run)
    run.set_defaults(handler=run_command)

    replay = subparsers.add_parser(
        "replay", help="play a recording's joint angles back to the servos",
        description="Play a recording (bmpuppet run --record) back at 24 Hz through the calibration's "
                    "limits and speed caps, with the same safe start and stop. Keys: space hold, q quit.")
    replay.add_argument("recording", type=Path, metavar="FILE.jsonl")
    _bus_arguments(replay)
    replay.set_defaults(handler=replay_command)

    bench = subparsers.add_parser(
        "bench", help="measure the loop: oscillator step, tick compute, lateness, bus time",
        description="Measure in one run and print as ratios: numpy oscillator against torch, a tick's compute "
                    "against the 41.7 ms budget, lateness over real-time ticks on the emulator, bus time "
                    "through the pty emulator at 57,600 and 1,000,000 baud against the wire-time floor.")
    bench.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="model to time (default: the shipped one)")
    bench.add_argument("--calibration", type=Path, default=EXAMPLE_CALIBRATION)
    bench.add_argument("--ticks", type=int, default=2000, help="real-time ticks for the lateness part (default 2000)")
    bench.add_argument("--training", action="store_true",
                       help="instead, train the model again from scratch with the configuration it records "
                            "(minutes) and time it against the 10-minute target")
    bench.add_argument("--data", type=Path, default=DEFAULT_GAITSET, metavar="SET.npz",
                       help="with --training: the gait set the model was trained on (default: the shipped one)")
    bench.add_argument("--fresh", action="store_true",
                       help="with --training: no model to repeat; time what `bmpuppet train --data SET.npz --jobs N "
                            "--seed S` does (the default recipe, N seeds side by side, in memory)")
    bench.add_argument("--jobs", type=int, default=None, metavar="N",
                       help="with --fresh: seeds side by side (default: this machine's cores)")
    bench.add_argument("--seed", type=int, default=0, help="with --fresh: the first seed (default 0)")
    bench.add_argument("--web", action="store_true",
                       help="instead, measure the loop's lateness with the web panel open in headless Chromium "
                            "windows and OSC at 50 messages a second, against a bare sleep loop (uses --ticks)")
    bench.add_argument("--browsers", type=int, default=3, metavar="N", help="with --web: browsers (default 3)")
    bench.add_argument("--chromium", type=Path, default=Path("/usr/bin/chromium"), metavar="PATH",
                       help="with --web: the Chromium to open (default /usr/bin/chromium)")
    bench.add_argument("--lead", action="store_true",
                       help="instead, run each gait of --model on the emulated chain (virtual clock, auto tempo) "
                            "with the lead off and auto, and print the worst joint's tracking p99 of each")
    bench.add_argument("--json", action="store_true", help="print the results as JSON")
    bench.set_defaults(handler=bench_command)


def _bus_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--port", metavar="DEV", help="serial port of the servos (default: the calibration's)")
    where.add_argument("--mock", action="store_true", help="drive an emulated servo chain, in-process")
    parser.add_argument("--baud", type=int, help="baud rate (default: the calibration's)")
    parser.add_argument("--calibration", type=Path, default=EXAMPLE_CALIBRATION, metavar="YAML",
                        help="puppet calibration (default: the example puppet)")
    parser.add_argument("--clock", choices=("real", "virtual"), default="real",
                        help="virtual: run as fast as possible on a simulated clock (--mock only)")
    parser.add_argument("--feedback-every", type=int, default=2, metavar="N",
                        help="read present positions and hardware status every N ticks (default 2)")
    parser.add_argument("--max-bus-failures", type=int, default=5, metavar="N",
                        help="stop after N ticks in a row fail on the bus (default 5)")
    parser.add_argument("--max-tracking-deg", type=float, default=10.0, metavar="DEG",
                        help="warn when a joint's tracking error p99 over a second passes this (default 10)")
    parser.add_argument("--no-display", action="store_true",
                        help="print a status line once a second instead of the live figure")
    parser.add_argument("--reconnect", type=float, metavar="SECONDS",
                        help="when the adapter goes away or every servo falls silent, wait up to SECONDS for "
                             "them to come back (same device path) and go on with a safe start (default: stop)")
    dynamics_argument(parser, " (--mock only)")
    fault_arguments(parser, "seconds since the --mock chain was made (--mock only)")


class OptionError(BmpuppetError):
    """An error of one option's value, named first; keeps the exit code of its cause."""

    def __init__(self, option: str, cause: BmpuppetError) -> None:
        super().__init__(f"{option}: {cause}")
        self.exit_code = cause.exit_code


NO_HARDWARE_HINT = "neither --port nor --mock given: to run without hardware, add --mock (an emulated servo chain)"


class _NamedOptions:
    """Errors raised while a run starts become errors of the option behind them: a calibration
    error is --calibration's, an existing output --record's, a port that cannot be opened without
    --port or --mock says how to run without hardware."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args

    def __enter__(self) -> _NamedOptions:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        from bmpuppet.bus.base import PortError
        from bmpuppet.puppet.calibration import CalibrationError
        if isinstance(value, CalibrationError):
            raise OptionError("--calibration", value) from None
        if isinstance(value, OverwriteError):
            raise OptionError("--record", value) from None
        if isinstance(value, PortError) and self.args.port is None and not self.args.mock:
            raise PortError(f"{NO_HARDWARE_HINT}; for servos, the calibration's port: {value}") from None


def _check_baud(baud: int | None) -> None:
    from bmpuppet.bus.control_table import BAUD_RATES
    if baud is not None and baud not in BAUD_RATES.values():
        raise InputError(f"--baud {baud} is not an X-series baud rate; "
                         f"choose one of {', '.join(map(str, BAUD_RATES.values()))}")


def _check_gaits(args: argparse.Namespace) -> tuple[str, ...]:
    """--model must load and --gait and --schedule name its gaits, before anything moves;
    returns the model's gait names."""
    from bmpuppet.network.model import load_model
    from bmpuppet.schedule import ScheduleError, check_gaits, parse_schedule
    try:
        gait_names = load_model(args.model).gait_names
    except BmpuppetError as exc:
        raise OptionError("--model", exc) from None
    if args.gait is not None and args.gait not in gait_names:
        raise InputError(f"--gait: unknown gait {args.gait!r}; known: {', '.join(gait_names)}")
    if args.schedule is not None:
        try:
            check_gaits(parse_schedule(args.schedule), gait_names)
        except ScheduleError as exc:
            raise OptionError("--schedule", exc) from None
    return tuple(gait_names)


def _check_record(record: Path | None) -> None:
    if record is not None and not record.parent.is_dir():
        raise InputError(f"--record {record}: folder {record.parent} does not exist")


def _bus_options(args: argparse.Namespace) -> BusOptions:
    from bmpuppet.control.session import BusOptions
    _check_baud(args.baud)
    return BusOptions(calibration=args.calibration, port=args.port, mock=args.mock, baud=args.baud,
                      clock=args.clock, feedback_every=args.feedback_every,
                      max_bus_failures=args.max_bus_failures, max_tracking_deg=args.max_tracking_deg,
                      reconnect=args.reconnect, faults=faults_from(args), dynamics=args.dynamics)


class _Screen:
    """Writes to the terminal until it goes away (a hang-up): the run and its recording must
    not end because nobody is watching any more."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.gone = False

    def write(self, text: str) -> None:
        if self.gone:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except OSError:
            self.gone = True


class LiveDisplay:
    """The braille figure redrawn in place at DISPLAY_HZ (wall time, also on a virtual clock)."""

    def __init__(self, stream: TextIO, calibration: Path, gait_names: Sequence[str] | None) -> None:
        from bmpuppet.puppet.calibration import load_calibration
        from bmpuppet.render.terminal import LiveFigure, TickRate
        self.screen = _Screen(stream)
        size = shutil.get_terminal_size()
        columns = max(10, min(FIGURE_COLUMNS, (size.columns - 3) // 2))
        rows = max(4, min(FIGURE_ROWS, size.lines - 12))      # room for the status, a warning and the keys
        self.figure = LiveFigure(load_calibration(calibration).segments, columns, rows, gait_names)
        self._last = 0.0
        self._rate = TickRate()

    def __enter__(self) -> LiveDisplay:
        from bmpuppet.render.terminal import CLEAR_SCREEN, HIDE_CURSOR
        self.screen.write(CLEAR_SCREEN + HIDE_CURSOR)
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        from bmpuppet.render.terminal import SHOW_CURSOR
        self.screen.write(SHOW_CURSOR + "\n")

    def notice(self, text: str) -> None:
        """Show `text` under the figure until the next frame (e.g. "reconnecting: ...")."""
        from bmpuppet.render.terminal import CLEAR_LINE_END
        self.screen.write(f"\r{text}{CLEAR_LINE_END}")

    def __call__(self, record: TickRecord, telemetry: Telemetry) -> None:
        rate = self._rate(record.tick)
        now = time.monotonic()
        if now - self._last >= 1.0 / DISPLAY_HZ:
            self._last = now
            size = shutil.get_terminal_size()      # warnings wrap to the terminal as it is now
            self.screen.write(self.figure.frame(record, telemetry, rate, size.columns, size.lines))


class StatusLines:
    """--no-display or a pipe: a status line a second, and each warning raised or cleared and
    each note one line as it happens (a note repeated within its NOTE_SECONDS once)."""

    def __init__(self, stream: TextIO) -> None:
        from bmpuppet.render.terminal import TickRate
        self.screen = _Screen(stream)
        self._last: float | None = None
        self._rate = TickRate()
        self._next_event = 0
        self._last_note: WarningEvent | None = None

    def __enter__(self) -> StatusLines:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        return None

    def notice(self, text: str) -> None:
        """A line of its own (e.g. "reconnecting: ...")."""
        self.screen.write(text + "\n")

    def __call__(self, record: TickRecord, telemetry: Telemetry) -> None:
        from bmpuppet.control.warnings import NOTE_SECONDS
        from bmpuppet.render.terminal import status_line
        for event in telemetry.warnings.since(self._next_event):
            self._next_event = event.serial + 1
            if event.kind == "note":
                last = self._last_note
                if last is not None and last.text == event.text and event.t - last.t <= NOTE_SECONDS:
                    continue
                self._last_note = event
            self.screen.write(event.line + "\n")
        rate = self._rate(record.tick)
        now = time.monotonic()
        if self._last is None:
            self._last = now
        elif now - self._last >= STATUS_SECONDS:
            self._last = now
            self.screen.write(status_line(record, telemetry, rate) + "\n")


def _display(args: argparse.Namespace, calibration: Path,
             gait_names: Sequence[str] | None) -> LiveDisplay | StatusLines:
    if args.no_display or not sys.stdout.isatty():
        return StatusLines(sys.stdout)
    return LiveDisplay(sys.stdout, calibration, gait_names)


def _finish(summary: RunSummary) -> int:
    """Print the summary (if anyone is still there to read it); the exit code says why it stopped."""
    stream = sys.stdout if summary.exit_code == 0 else sys.stderr
    try:
        for warning in summary.warnings:
            print(f"bmpuppet: warning: {warning}", file=sys.stderr)
        for line in summary.lines():
            print(line, file=stream)
    except OSError:
        pass
    return summary.exit_code


def _commands() -> TerminalKeys | LineCommands | NoCommands:
    """Keys from the terminal, lines from a pipe, or nothing when there is no stdin at all."""
    from bmpuppet.control.commands import NoCommands
    from bmpuppet.control.keyboard import open_input
    try:
        return open_input(sys.stdin.fileno())
    except (AttributeError, ValueError, OSError):
        return NoCommands()


def run_command(args: argparse.Namespace) -> int:
    from bmpuppet.control.session import RunOptions, run_puppet
    from bmpuppet.control.lead import parse_lead
    from bmpuppet.control.tempo import parse_tempo
    options = RunOptions(bus=_bus_options(args), model=args.model, gait=args.gait, schedule=args.schedule,
                         seconds=args.seconds, filter_passes=args.filter_passes, record=args.record,
                         force=args.force, tempo=parse_tempo(args.tempo), lead_ms=parse_lead(args.lead))
    gait_names = _check_gaits(args)
    _check_record(args.record)
    with _NamedOptions(args), _commands() as keys, _display(args, args.calibration, gait_names) as display, \
            RemoteControl(args, keys, display.notice) as remote:
        summary = run_puppet(options, remote.commands, [display, *remote.observers], notify=remote.notify)
        remote.finish(summary)
    return _finish(summary)


def replay_command(args: argparse.Namespace) -> int:
    from bmpuppet.control.session import replay
    with _NamedOptions(args), _commands() as commands, _display(args, args.calibration, None) as display:
        summary = replay(args.recording, _bus_options(args), commands, [display], notify=display.notice)
    return _finish(summary)


def bench_command(args: argparse.Namespace) -> int:
    import json

    from bmpuppet.control.bench import format_bench, run_bench
    if args.lead and (args.training or args.web):
        raise InputError("bench: give one of --lead, --training and --web")
    if args.lead:
        from bmpuppet.control.lead_bench import format_lead_bench, lead_bench, lead_bench_dict
        measured = lead_bench(args.model, args.calibration)
        print(json.dumps(lead_bench_dict(measured), indent=2) if args.json else format_lead_bench(measured))
        return 0
    if args.training:
        from bmpuppet.network.training import require_training_extra

        require_training_extra("bmpuppet bench --training")
        from bmpuppet.files import machine
        from bmpuppet.network.training.benchmark import (format_fresh, format_training, fresh_training, training,
                                                          verdict_ok)
        from bmpuppet.network.training.config import TrainConfig
        from bmpuppet.network.training.seeds import default_jobs

        if args.fresh:
            jobs = default_jobs() if args.jobs is None else args.jobs
            run = fresh_training(args.data, jobs, TrainConfig(seed=args.seed))
            results = {"machine": machine(), "fresh_training": run}
            print(json.dumps(results, indent=2) if args.json else format_fresh(results))
            return 0 if verdict_ok(run) else 1
        results = {"machine": machine(), "training": training(args.model, args.data)}
        print(json.dumps(results, indent=2) if args.json else format_training(results))
        return 0 if results["training"]["same_weights"] or verdict_ok(results["training"]) else 1
    if args.web:
        from bmpuppet.files import machine
        from bmpuppet.web.bench import format_web_lateness, web_lateness
        results = {"machine": machine(), "web_lateness": web_lateness(args.model, args.calibration, args.ticks,
                                                                      args.browsers, args.chromium)}
        print(json.dumps(results, indent=2) if args.json else format_web_lateness(results))
        return 0
    results = run_bench(args.model, args.calibration, realtime_ticks=args.ticks)
    print(json.dumps(results, indent=2) if args.json else format_bench(results))
    return 0
