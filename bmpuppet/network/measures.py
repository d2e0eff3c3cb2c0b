"""The bodily and rhythmic measures that every part of the evaluation shares.

A body keeps its thighs and shanks, no marker outruns the gait it belongs to, and a gait
repeats: these functions measure that on frames, whatever run the frames come from (a steady
gait, a switch, a blend of labels). Markers in metres; frames in the networks' [-1, 1] units.
"""

from __future__ import annotations

import numpy as np

from bmpuppet.markers import BONES, INDEX

BONE_TOLERANCE = 0.05
JUMP_FACTOR = 1.5
LEG_BONES = ("thigh_r", "shank_r", "thigh_l", "shank_l")
# A gait's reach: the fore-aft and vertical range of the limbs' far markers, against the data's,
# within REACH_TOLERANCE of it or REACH_FLOOR_M where that is more (a small range's few mm).
REACH_MARKERS = ("r_ankle", "l_ankle", "r_knee", "l_knee", "r_wrist", "l_wrist", "r_elbow", "l_elbow")
REACH_INDEX = [INDEX[name] for name in REACH_MARKERS]
REACH_TOLERANCE = 0.03
REACH_FLOOR_M = 0.01


def bone_lengths(markers: np.ndarray) -> np.ndarray:
    """(..., 4) lengths of the thighs and shanks of markers (..., 15, 2)."""
    pairs = [(INDEX[a], INDEX[b]) for a, b in (BONES[name] for name in LEG_BONES)]
    return np.stack([np.linalg.norm(markers[..., a, :] - markers[..., b, :], axis=-1) for a, b in pairs], axis=-1)


def largest_moves(markers: np.ndarray) -> np.ndarray:
    """(N-1, ...) largest marker displacement between consecutive frames of markers (N, ..., 15, 2)."""
    return np.linalg.norm(np.diff(markers, axis=0), axis=-1).max(axis=-1)


def frame_smoothness(markers: np.ndarray) -> np.ndarray:
    """(N-1, ...) the paper's smoothness measure: mean absolute frame-to-frame difference of the
    30 coordinates of markers (N, ..., 15, 2), the n-th value being frame n+1 against frame n."""
    return np.abs(np.diff(markers, axis=0)).mean(axis=(-2, -1))


def oscillation_period(frames: np.ndarray, max_lag: int) -> tuple[int, float]:
    """(lag, its mean squared self-difference): the smallest lag that repeats the frames best."""
    span = len(frames) - max_lag
    differences = np.array([((frames[lag:lag + span] - frames[:span]) ** 2).mean()
                            for lag in range(1, max_lag + 1)])
    threshold = 2.0 * differences.min() + 1e-9
    lag = int(np.nonzero(differences <= threshold)[0][0]) + 1
    return lag, float(differences[lag - 1])


def recurrence_error(frames: np.ndarray, before: np.ndarray, gap: int) -> float:
    """The largest, over frames (W, D), of the smallest mean squared difference between a frame
    and any frame of the run from len(before) frames up to `gap` frames before it; `before`
    (R, D) holds the frames that came just before `frames`.

    How far a run is from coming back to postures it has shown, whatever its period: a run that
    has settled onto a closed curve keeps coming back, and a stride of 19.7 frames, which repeats
    at no whole lag, does so as well as a stride of 20. It is never above the largest frame's
    difference at any whole lag from `gap` to len(before), whose partners are among the frames
    it looks at; a run that slips from its stride now and then, or whose rhythms do not lock,
    does not come back. `gap` keeps the frames just before out (a slow posture is near its
    neighbours).
    """
    run = np.concatenate([before, frames])
    squares = (run ** 2).sum(axis=1)
    distances = squares[len(before):, None] + squares[None, :] - 2.0 * frames @ run.T
    now = np.arange(len(frames))[:, None] + len(before)
    then = np.arange(len(run))[None, :]
    allowed = (then <= now - gap) & (then >= now - len(before))
    nearest = np.where(allowed, distances, np.inf).min(axis=1)
    return float(np.maximum(nearest, 0.0).max() / frames.shape[1])


def reach(markers: np.ndarray, cycle: np.ndarray) -> tuple[float, float, str]:
    """How far the frames' reach is from the data cycle's: (the largest gap between a range of
    markers (N, 15, 2) and the same range of cycle (P, 15, 2), over what it may be, below 1 when
    every range is within REACH_TOLERANCE or REACH_FLOOR_M; that range's ratio to the data's;
    which it is, e.g. "r_ankle x"), over the x and y of every marker of REACH_MARKERS."""
    ranges = np.ptp(np.asarray(markers)[:, REACH_INDEX], axis=0)
    data = np.ptp(np.asarray(cycle)[:, REACH_INDEX], axis=0)
    gaps = np.abs(ranges - data) / np.maximum(REACH_TOLERANCE * data, REACH_FLOOR_M)
    marker, axis = np.unravel_index(int(np.argmax(gaps)), gaps.shape)
    return float(gaps[marker, axis]), float(ranges[marker, axis] / data[marker, axis]), \
        f"{REACH_MARKERS[marker]} {'xy'[axis]}"
