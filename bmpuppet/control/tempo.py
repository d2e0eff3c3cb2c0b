"""Motion time and tempo: how many network frames the puppet plays per 24 Hz tick.

The loop ticks at 24 Hz of wall time whatever the tempo; motion time advances by `tempo`
network frames a tick (1 = real time). The network steps when motion time crosses a frame and
the joint angles and markers between two frames are interpolated, so a slow tempo is smooth,
not a staircase. Schedules and recordings keep counting ticks of wall time.

`auto` plays each gait or blend at the largest tempo up to 1 at which every joint keeps within
its max_speed_dps and, with a tracking forecast (control.tracking_forecast), its predicted
tracking p99 with the lead within --max-tracking-deg: on a gait change the network's next
seconds are previewed (its output under the new label) and, once past the transition, the
joint with the least room sets the gait's tempo; the tempo glides there over about half a
second. Because the transition begins while the tempo is still gliding, and may itself be
faster than either gait, every tick is also bounded by the frames it actually plays: no joint
exceeds its speed through the change either.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from bmpuppet.errors import InputError
from bmpuppet.markers import JOINT_NAMES
from bmpuppet.puppet.gait_fit import TempoFit

MIN_TEMPO = 0.1
MAX_TEMPO = 1.0
TEMPO_STEP = 0.1            # what [ and ] change
GLIDE_SECONDS = 0.5         # how long auto takes to reach a new gait's tempo
AUTO_MARGIN = 0.95          # auto aims at 95 % of the limit ...
BOUND_MARGIN = 0.97         # ... and never passes 97 % in a tick, so goals rounded to ticks stay within it
LOOKAHEAD_FRAMES = 96       # 4 s of motion previewed at a change ...
SETTLE_FRAMES = 24          # ... of which the first second is the transition, the rest the new gait
_SNAP = 1e-9

Frame = tuple[np.ndarray, np.ndarray]   # markers (15, 2) metres, angles (8,) degrees
Upcoming = Callable[[int], Sequence[np.ndarray]]   # n -> the angles of the next n frames the network makes


def parse_tempo(text: str) -> float | None:
    """`auto` -> None, or a fixed tempo in MIN_TEMPO..MAX_TEMPO network frames a tick."""
    if text.strip().lower() == "auto":
        return None
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--tempo must be auto or a number of frames a tick, got {text!r}") from None
    return check_tempo(value)


def check_tempo(value: float) -> float:
    """`value` if it is a tempo the loop plays (MIN_TEMPO..MAX_TEMPO), else InputError."""
    if not MIN_TEMPO <= value <= MAX_TEMPO:
        raise InputError(f"--tempo must be between {MIN_TEMPO:g} and {MAX_TEMPO:g} (1 = real time), got {value:g}")
    return value


def fitting_tempo(angles: np.ndarray, limits_dps: np.ndarray, fps: float) -> TempoFit:
    """The largest tempo (at most 1, with AUTO_MARGIN) at which consecutive frames of `angles`
    (N, 8) keep every joint within `limits_dps`, and the joint that sets it (None at 1)."""
    peaks = np.abs(np.diff(angles, axis=0)).max(axis=0) * fps
    with np.errstate(divide="ignore"):
        room = AUTO_MARGIN * np.where(peaks > 0, limits_dps / peaks, np.inf)
    slowest = int(room.argmin())
    if room[slowest] >= MAX_TEMPO:
        return TempoFit(MAX_TEMPO, None)
    return TempoFit(float(room[slowest]), JOINT_NAMES[slowest])


@dataclass(frozen=True)
class TrackingFit:
    """The largest tempo (up to the one asked) at which the predicted tracking p99 stays under
    the bound; the joint that sets it (None when the bound holds at the tempo asked); and the
    worst joint's predicted p99 at that tempo, in degrees. When even the slowest tempo leaves a
    joint above the bound (`out_of_reach`: its sag and friction alone pass it, which no tempo
    changes), the tempo is the one asked and `p99_deg` that joint's at the slowest."""

    tempo: float
    joint: str | None
    p99_deg: float
    out_of_reach: bool = False


class Forecast(Protocol):
    """What auto tempo asks of a tracking forecast (control.tracking_forecast.TrackingForecast)."""

    def fit(self, angles: np.ndarray, bound_deg: float, lowest: float, upper: float) -> TrackingFit:
        """The largest tempo from `lowest` to `upper` at which `angles` keep within `bound_deg`."""


@dataclass(frozen=True)
class TempoChoice:
    """Why auto chose its tempo for a gait or blend: the largest the speed limits allow and, with a
    forecast (control.tracking_forecast), the largest at which the predicted tracking p99 stays
    within the bound; the tempo is the lower."""

    speed: TempoFit
    tracking: TrackingFit | None = None
    bound_deg: float = math.inf

    @property
    def tempo(self) -> float:
        return self.speed.tempo if self.tracking is None else min(self.speed.tempo, self.tracking.tempo)

    def reasons(self) -> str:
        """Both reasons: `speed: knee_r sets 0.77 (its speed limit); tracking: ...`."""
        speed = (f"speed: {self.speed.joint} sets {self.speed.tempo:.2f} (its speed limit)" if self.speed.joint
                 else "speed: every joint within its speed limit at 1.00")
        if self.tracking is None:
            return f"{speed}; tracking: not predicted"
        fit = self.tracking
        if fit.joint is None:
            tracking = (f"tracking: predicted p99 at most {fit.p99_deg:.1f} deg at {fit.tempo:.2f}, within "
                        f"{self.bound_deg:g}")
        elif fit.out_of_reach:
            tracking = (f"tracking: {fit.joint}'s predicted p99 is {fit.p99_deg:.1f} deg even at {MIN_TEMPO:g}, above "
                        f"{self.bound_deg:g}, from its sag and friction, which no tempo changes: the speed's tempo is "
                        "kept; raise --max-tracking-deg, or lighten the limb")
        else:
            tracking = (f"tracking: {fit.joint} sets {fit.tempo:.2f}, where its predicted p99 reaches "
                        f"{self.bound_deg:g} deg")
        return f"{speed}; {tracking}"


class MotionTime:
    """Motion time in network frames over a short buffer of frames pulled from `next_frame`.

    `frame` is the index of the first buffered frame (motion time lies between it and the next);
    frames are pulled only when needed, so at tempo 1 the network steps exactly once a tick.
    """

    def __init__(self, next_frame: Callable[[], Frame]) -> None:
        self._next_frame = next_frame
        self._frames: deque[Frame] = deque()
        self.frame = 0
        self.position = 0.0

    def _need(self, count: int) -> None:
        while len(self._frames) < count:
            self._frames.append(self._next_frame())

    @property
    def fraction(self) -> float:
        """How far motion time is past `frame`, 0 <= fraction < 1."""
        return self.position - self.frame

    def pose(self) -> Frame:
        """Markers and angles at the present motion time, interpolated between two frames."""
        f = self.fraction
        if f == 0.0:
            self._need(1)
            markers, angles = self._frames[0]
            return markers.copy(), angles.copy()
        self._need(2)
        (m0, a0), (m1, a1) = self._frames[0], self._frames[1]
        return m0 + f * (m1 - m0), a0 + f * (a1 - a0)

    def last_frame(self) -> Frame:
        """The newest frame pulled so far (where a preview of the network continues from)."""
        self._need(1)
        return self._frames[-1]

    def angles_ahead(self, offsets: np.ndarray, upcoming: Upcoming) -> np.ndarray:
        """Each joint's angle at motion time plus its own offset (network frames, >= 0),
        interpolated between the frames that will be played: the ones pulled already, then
        `upcoming(n)`, the angles of the next n frames the source will make under its present
        label (its preview). Nothing is pulled: the network does not step ahead of the motion,
        so a gait change still takes effect at the next frame."""
        at, index, table = self._ahead(offsets, upcoming, 2)
        joints = np.arange(len(at))
        low, high = table[index, joints], table[index + 1, joints]
        return low + (at - index) * (high - low)

    def steps_at(self, offsets: np.ndarray, upcoming: Upcoming) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`steps_ahead` for each joint at its own offset ahead of motion time (the led pose):
        how far each is into its frame interval, that interval's angle change and the next's."""
        at, index, table = self._ahead(offsets, upcoming, 3)
        joints = np.arange(len(at))
        a0, a1, a2 = (table[index + k, joints] for k in range(3))
        return at - index, a1 - a0, a2 - a1

    def _ahead(self, offsets: np.ndarray, upcoming: Upcoming, span: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions past `frame` of each joint at its offset, the frame each lies in, and the
        angles (N, joints) of the frames from `frame` to `span` - 1 past the farthest."""
        self._need(1)
        width = len(self._frames[0][1])
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape != (width,) or not np.all(offsets >= 0):
            raise ValueError(f"offsets must be {width} frames >= 0, got {offsets!r}")
        at = self.fraction + offsets
        index = np.floor(at).astype(int)
        need = int(index.max()) + span
        known = [angles for _, angles in self._frames][:need]
        if len(known) < need:
            known += list(upcoming(need - len(known)))
        return at, index, np.asarray(known, dtype=float)

    def steps_ahead(self) -> tuple[np.ndarray, np.ndarray]:
        """Angle change of the frame interval motion time is in, and of the one after it."""
        self._need(3)
        (_, a0), (_, a1), (_, a2) = list(self._frames)[:3]
        return a1 - a0, a2 - a1

    def advance(self, tempo: float) -> None:
        """Move motion time on by `tempo` frames, pulling the frames it crosses."""
        self.position += tempo
        nearest = round(self.position)
        if abs(self.position - nearest) < _SNAP:
            self.position = float(nearest)
        while self.position >= self.frame + 1:
            self._need(2)
            self._frames.popleft()
            self.frame += 1


def tick_bound(fraction: float | np.ndarray, step0: np.ndarray, step1: np.ndarray, per_tick: np.ndarray) -> float:
    """The largest tempo whose move from `fraction` into the interval `step0` and on into `step1`
    (angle changes per frame) keeps every joint's change within `per_tick` degrees."""
    return float(max(0.0, min(MAX_TEMPO, joint_bounds(fraction, step0, step1, per_tick).min())))


def joint_bounds(fraction: float | np.ndarray, step0: np.ndarray, step1: np.ndarray,
                 per_tick: np.ndarray) -> np.ndarray:
    """For each joint, the most frames it may move from `fraction` (one for all joints, or each
    joint's own) into the interval `step0` and on into `step1` (angle changes per frame) within
    `per_tick` degrees (inf for a joint standing still)."""
    s0, s1 = np.abs(step0), np.abs(step1)
    rest = 1.0 - np.asarray(fraction, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inside = np.where(s0 > 0, per_tick / s0, np.inf)
        beyond = np.where(s1 > 0, rest + (per_tick - rest * s0) / s1, np.inf)
    return np.where(inside <= rest, inside, beyond)


def led_bound(moves: np.ndarray, before: np.ndarray, rate: np.ndarray) -> float:
    """The largest tempo T at which each led goal moves at most `moves` frames in a tick, when
    it stood `before` frames ahead of the motion and will stand `rate` * T frames ahead (its
    lead grows with the tempo): it moves T + rate T - before frames."""
    return float(max(0.0, min(MAX_TEMPO, ((moves + before) / (1.0 + rate)).min())))


class Tempo:
    """The tempo of a run: fixed, or auto. `choices` keeps, per gait or blend, the tempo auto
    chose for it and why (the summary reports them)."""

    def __init__(self, fixed: float | None, limits_dps: np.ndarray, fps: float,
                 forecast: Forecast | None = None, max_tracking_deg: float = math.inf) -> None:
        self.auto = fixed is None
        self.value = MAX_TEMPO if fixed is None else float(fixed)
        self.limits_dps = np.asarray(limits_dps, dtype=float)
        self.fps = float(fps)
        self.forecast = forecast
        self.max_tracking_deg = float(max_tracking_deg)
        self.choices: dict[str, TempoChoice] = {}
        self._glide_ticks = max(1, round(GLIDE_SECONDS * self.fps))
        self._start = self._end = self.value
        self._left = 0

    def retarget(self, angles_ahead: np.ndarray, label: str, glide: bool) -> None:
        """Auto: aim at the tempo that fits these upcoming angles (N, 8) once past the transition
        (SETTLE_FRAMES); glide there unless this is the start of the run."""
        if not self.auto:
            return
        choice = self.choose(angles_ahead[SETTLE_FRAMES:])
        target = choice.tempo
        if label not in self.choices or target < self.choices[label].tempo:
            self.choices[label] = choice
        self._start, self._end = self.value, target
        self._left = self._glide_ticks if glide else 0
        if not glide:
            self.value = target

    @property
    def targets(self) -> dict[str, float]:
        """The lowest tempo auto chose for each gait or blend it played."""
        return {label: choice.tempo for label, choice in self.choices.items()}

    def choose(self, angles: np.ndarray) -> TempoChoice:
        """The tempo auto gives these angles (N, 8) of a gait past its transition, and why."""
        speed = fitting_tempo(angles, self.limits_dps, self.fps)
        if self.forecast is None or not math.isfinite(self.max_tracking_deg):
            return TempoChoice(speed)
        tracking = self.forecast.fit(angles, self.max_tracking_deg, MIN_TEMPO, speed.tempo)
        return TempoChoice(speed, tracking, self.max_tracking_deg)

    def next_tempo(self, motion: MotionTime, led: tuple[np.ndarray, np.ndarray, Upcoming] | None = None) -> float:
        """The tempo of the coming tick: the glide, bounded by the frames it will play (auto).

        With a lead (control.lead), `led` is where each joint's goal stood last tick (frames
        ahead of the motion), the frames ahead per unit of tempo it will stand at now, and the
        source's upcoming frames: the frames the led goals pass through bound the tempo too, for
        they run ahead of the motion, where the gait may be faster."""
        if not self.auto:
            return self.value
        if self._left > 0:
            self._left -= 1
            done = 1.0 - self._left / self._glide_ticks
            self.value = self._start + (self._end - self._start) * done
        else:
            self.value = self._end
        step0, step1 = motion.steps_ahead()
        per_tick = BOUND_MARGIN * self.limits_dps / self.fps
        bound = tick_bound(motion.fraction, step0, step1, per_tick)
        if led is not None:
            before, rate, upcoming = led
            moves = joint_bounds(*motion.steps_at(before, upcoming), per_tick)
            bound = min(bound, led_bound(moves, before, rate))
        return min(self.value, bound)

    def nudge(self, direction: int) -> None:
        """[ or ]: a fixed tempo one TEMPO_STEP lower or higher than now (leaves auto)."""
        self.set(min(MAX_TEMPO, max(MIN_TEMPO, round(self.value + direction * TEMPO_STEP, 1))))

    def set(self, fixed: float | None) -> None:
        """A fixed tempo, or None to go back to auto (at the current value, gliding to the next target)."""
        if fixed is None:
            self.auto = True
            self._start, self._left = self.value, self._glide_ticks
            return
        self.auto = False
        self.value = float(fixed)

    def describe(self) -> str:
        return f"{'auto ' if self.auto else ''}{self.value:.2f}"
