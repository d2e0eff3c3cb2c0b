"""The trained oscillator at run time, one frame per call, in numpy only (never torch).

The 24 Hz loop calls `step` every tick, so the arithmetic works in preallocated float64
buffers: a step is a few matrix-vector products and no Python-level loops. The label's input
drive is computed once per gait change, not per frame.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from bmpuppet.errors import InputError
from bmpuppet.network.model import Model, load_model
from bmpuppet.schedule import label_vector

MAX_FILTER_PASSES = 2


class FilterPassesError(InputError, ValueError):
    """filter_passes must be 0, 1 or 2."""


def _checked_passes(passes: int) -> int:
    if isinstance(passes, bool) or passes not in range(MAX_FILTER_PASSES + 1):
        raise FilterPassesError(f"filter passes must be 0, 1 or 2, got {passes!r}")
    return int(passes)


class Oscillator:
    """Steps a Model: Elman generator, then 0, 1 or 2 passes of the transition filter."""

    def __init__(self, model: Model, filter_passes: int = 2) -> None:
        self.model = model
        self.gait_names: tuple[str, ...] = model.gait_names
        self._w_label = np.ascontiguousarray(model.w_label, dtype=np.float64)
        self._w_context = np.ascontiguousarray(model.w_context, dtype=np.float64)
        self._b_hidden = np.asarray(model.b_hidden, dtype=np.float64)
        self._w_out = np.ascontiguousarray(model.w_out, dtype=np.float64)
        self._b_out = np.asarray(model.b_out, dtype=np.float64)
        self._f_w_in = np.ascontiguousarray(model.f_w_in, dtype=np.float64)
        self._f_b_in = np.asarray(model.f_b_in, dtype=np.float64)
        self._f_w_out = np.ascontiguousarray(model.f_w_out, dtype=np.float64)
        self._f_b_out = np.asarray(model.f_b_out, dtype=np.float64)
        self._half_span = 0.5 * (model.hi - model.lo)
        self._centre = model.lo + self._half_span
        hidden, coords = model.hidden, model.w_out.shape[0]
        self._h = np.zeros(hidden)
        self._pre = np.zeros(hidden)
        self._drive = np.zeros(hidden)
        self._units = np.zeros((MAX_FILTER_PASSES + 1, coords))
        self._filter_h = np.zeros(model.filter_hidden)
        self._metres = np.zeros(coords)
        self._label = np.zeros(len(self.gait_names))
        self._filter_passes = 0
        self.filter_passes = filter_passes
        self.set_gait(self.gait_names[0])

    @classmethod
    def from_file(cls, path: str | os.PathLike, filter_passes: int = 2) -> Oscillator:
        """Load a model file and wrap it."""
        return cls(load_model(path), filter_passes)

    @property
    def filter_passes(self) -> int:
        return self._filter_passes

    @filter_passes.setter
    def filter_passes(self, passes: int) -> None:
        self._filter_passes = _checked_passes(passes)

    @property
    def label(self) -> np.ndarray:
        """The current label vector, in gait_names order (a copy)."""
        return self._label.copy()

    @property
    def state(self) -> np.ndarray:
        """The hidden (context) state, a copy; assign to restore a saved state."""
        return self._h.copy()

    @state.setter
    def state(self, hidden: np.ndarray) -> None:
        hidden = np.asarray(hidden, dtype=np.float64)
        if hidden.shape != self._h.shape:
            raise InputError(f"hidden state must have shape {self._h.shape}, got {hidden.shape}")
        self._h[:] = hidden

    def set_gait(self, name: str) -> None:
        """Hold the one-hot label of gait `name` from the next step on."""
        self.set_blend({name: 1.0})

    def set_blend(self, weights: Mapping[str, float]) -> None:
        """Hold a convex mixture of gait labels; weights must be >= 0 and are normalised."""
        for name, weight in weights.items():
            if not np.isfinite(weight) or weight < 0:
                raise InputError(f"weight of {name} must be a finite number >= 0, got {weight}")
        label = label_vector(dict(weights), self.gait_names)
        total = label.sum()
        if total <= 0:
            raise InputError("blend weights add up to zero")
        self._label[:] = label / total
        np.dot(self._w_label, self._label, out=self._drive)
        self._drive += self._b_hidden

    def reset(self) -> None:
        """Back to the rest state (zero context), keeping the label."""
        self._h[:] = 0.0

    def _advance(self, passes: int) -> np.ndarray:
        """One generator step and `passes` filter passes, in [-1, 1] units (internal buffer)."""
        np.dot(self._w_context, self._h, out=self._pre)  # into its own buffer: out= must not alias an input
        self._pre += self._drive
        np.tanh(self._pre, out=self._h)
        units = self._units
        np.dot(self._w_out, self._h, out=units[0])
        units[0] += self._b_out
        np.tanh(units[0], out=units[0])
        for i in range(passes):
            np.dot(self._f_w_in, units[i], out=self._filter_h)
            self._filter_h += self._f_b_in
            np.tanh(self._filter_h, out=self._filter_h)
            np.dot(self._f_w_out, self._filter_h, out=units[i + 1])
            units[i + 1] += self._f_b_out
            np.tanh(units[i + 1], out=units[i + 1])
        return units[passes]

    def _to_metres(self, units: np.ndarray) -> np.ndarray:
        np.multiply(units, self._half_span, out=self._metres)
        self._metres += self._centre
        return self._metres.reshape(-1, 2).copy()

    def step(self) -> np.ndarray:
        """Advance one frame; markers (15, 2) in metres after `filter_passes` filter passes."""
        return self._to_metres(self._advance(self._filter_passes))

    def step_units(self) -> np.ndarray:
        """Advance one frame; raw, once and twice filtered output (3, 30) in [-1, 1] units."""
        self._advance(MAX_FILTER_PASSES)
        return self._units.copy()

    def run_batch(self, states: np.ndarray, frames: int, filter_passes: int = MAX_FILTER_PASSES,
                  labels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Run B copies of the network side by side from hidden states (B, hidden) under the
        current label, or under one label each (labels (B, gaits), convex mixtures in
        gait_names order), without touching this oscillator's own state or label.

        Returns the outputs (frames, B, filter_passes + 1, 30) in [-1, 1] units (raw first) and
        the hidden states after the last frame. The arithmetic is `step_units`'s, as products of
        matrices, so an evaluation of hundreds of runs costs a few hundred matrix products.
        """
        filter_passes = _checked_passes(filter_passes)
        h, drive = self._batch_start(states, labels)
        outputs = np.empty((frames, len(h), filter_passes + 1, len(self._b_out)))
        context_t, out_t = self._w_context.T, self._w_out.T
        f_in_t, f_out_t = self._f_w_in.T, self._f_w_out.T
        for t in range(frames):
            h = np.tanh(h @ context_t + drive)
            y = outputs[t, :, 0] = np.tanh(h @ out_t + self._b_out)
            for i in range(filter_passes):
                y = outputs[t, :, i + 1] = np.tanh(np.tanh(y @ f_in_t + self._f_b_in) @ f_out_t + self._f_b_out)
        return outputs, h

    def advance_batch(self, states: np.ndarray, frames: int, labels: np.ndarray | None = None) -> np.ndarray:
        """The hidden states after `frames` frames of run_batch from `states`, without its outputs:
        the same numbers, for the long runs whose frames nobody looks at (the output layer is a
        tenth of a frame's arithmetic at a batch of a few runs)."""
        h, drive = self._batch_start(states, labels)
        context_t = self._w_context.T
        for _ in range(frames):
            h = np.tanh(h @ context_t + drive)
        return h

    def _batch_start(self, states: np.ndarray, labels: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(hidden states (B, hidden), input drive) of a batch run, checked."""
        h = np.array(states, dtype=np.float64, ndmin=2)
        if h.shape[1:] != self._h.shape:
            raise InputError(f"hidden states must have shape (B, {len(self._h)}), got {h.shape}")
        if labels is None:
            return h, self._drive
        labels = np.asarray(labels, dtype=np.float64)
        if labels.shape != (len(h), len(self.gait_names)):
            raise InputError(f"labels must have shape ({len(h)}, {len(self.gait_names)}), got {labels.shape}")
        return h, labels @ self._w_label.T + self._b_hidden

    def preview(self, frames: int) -> np.ndarray:
        """The next `frames` markers (frames, 15, 2) in metres under the current label and filter
        passes, without advancing this oscillator (what is coming, e.g. to choose a tempo)."""
        return self.preview_from(self._h, frames)[0]

    def preview_from(self, hidden: np.ndarray, frames: int) -> tuple[np.ndarray, np.ndarray]:
        """The `frames` markers that follow hidden state `hidden` under the current label and
        filter passes, and the hidden state after them: a preview carried on where an earlier one
        ended, one frame at a time, instead of made again from the present state."""
        outputs, after = self.run_batch(hidden[None], frames, self._filter_passes)
        units = outputs[:, 0, self._filter_passes]
        return (units * self._half_span + self._centre).reshape(frames, -1, 2), after[0]

    def step_all(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance one frame; raw, once- and twice-filtered markers, each (15, 2) metres."""
        self._advance(MAX_FILTER_PASSES)
        raw, once, twice = (self._to_metres(u) for u in self._units)
        return raw, once, twice
