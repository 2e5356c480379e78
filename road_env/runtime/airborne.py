"""Tyre lift-off in the stream: airborne spans found, marked and bridged before the high-pass.

While the tyre touches the road the recovered road is right (``kt (zr - zu) = ms zs'' +
mu zu''``); while the wheel flies, the tyre-force estimate sits at minus the static load and
the recovered road follows the bottom of the flying tyre, not the road. The samples are
found from both accelerometers as in calibration
(:func:`road_env.calibration.liftoff.airborne_mask`: the contact force at most
:data:`~road_env.calibration.liftoff.LOAD_MARGIN` of the static load), widened by
``margin_s`` either side (:data:`BRIDGE_MARGIN_S`, none by default); each such **span**
(a run of them) is replaced, in the raw road that
feeds the linear-phase high-pass, by a **bridge** between the clean samples at its edges.

Lookahead: the high-pass holds the last ``2 M`` raw samples (``M`` its latency) and has
written the rows of samples up to ``M`` before the newest. A span is bridged in that
history as soon as it is known to have ended (``2 w + 1`` clean samples after its last
airborne one, ``w`` the margin in samples), so the rows of its own samples and of every
sample after it are written from the bridged road: no latency is added. The taps that
still saw the unbridged values reach ``M`` samples back, where they are tiny. A span
open for longer than about ``M`` samples has had rows written before it ended: those
samples are counted (``unbridged_samples``), marked like the rest, and bridged in what
the history still holds.

The bridge (measured on the rough test courses, ``docs/guide/tyre-force.md``): the road
under a flying wheel lies below the tyre (the raw estimate is an upper bound) and meets
it again at landing. The bridge is the mean (:data:`CHORD_WEIGHT`) of two guesses that
respect that bound: the straight chord from take-off to landing, and the road falling at
once to the landing level; each capped by the raw estimate.

Every decision depends on the samples only, never on how the stream is cut into chunks:
:meth:`AirborneBridge.block` cuts its block at the samples where a span closes, and
:meth:`AirborneBridge.step` does the same one sample at a time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from road_env.calibration.liftoff import LOAD_MARGIN
from road_env.plants.base import GRAVITY

__all__ = ["BRIDGE_MARGIN_S", "CHORD_WEIGHT", "AirborneBridge", "airborne_ratio", "bridge_fill"]

#: Seconds either side of the airborne samples that a span covers (and its bridge
#: replaces): none. Unlike a fit's band-pass, the tyre-force identity needs no margin: a
#: sample in contact is right whatever its contact force, and a margin replaces good road
#: (measured on the 1 in course at 5 m/s, production car: 0.079 with none, 0.084 with
#: 4 ms, 0.097 with 10 ms).
BRIDGE_MARGIN_S = 0.0
#: Weight of the chord in the bridge (the rest: the fall to the landing level). Measured
#: (``benchmarks/eval_liftoff.py --weights``): the 1 in course favours 0.25-0.5, the
#: rougher 1.5 and 2 in courses 0.75-1; 0.5 is within 0.04 of the best on the 1 in course.
CHORD_WEIGHT = 0.5


def airborne_ratio(gain_file: Any) -> float | None:
    """``mu/ms`` for the lift-off test of a gain file, or None where it cannot run.

    The test needs both accelerometers and a stage without a lag of its own, in the
    linear-phase mode (its latency is the lookahead): tyre-force files (``b / a`` of
    their calibrated ratios) and observer files of sensor set ``"both"`` (the file's car).
    """
    if gain_file.sensors != "both" or gain_file.filter.mode != "linear-phase":
        return None
    if gain_file.method == "tyre-force":
        return gain_file.tyre_force.b / gain_file.tyre_force.a
    if gain_file.method == "observer":
        return gain_file.car.mu / gain_file.car.ms
    return None


def bridge_fill(raw: np.ndarray, u: np.ndarray, left: float | None, right: float | None,
                weight: float = CHORD_WEIGHT) -> np.ndarray:
    """The bridged road over a span.

    Parameters
    ----------
    raw : numpy.ndarray
        The recovered road over (part of) the span: an upper bound on the road.
    u : numpy.ndarray
        The samples' positions in the span, in (0, 1): ``(i + 1) / (n + 1)`` for the
        ``i``-th of ``n``.
    left, right : float or None
        The road at the clean samples before and after the span (None: not known, at the
        stream's start or end).
    weight : float
        Weight of the chord (:data:`CHORD_WEIGHT`).
    """
    if left is None and right is None:
        return raw.copy()
    if right is None:  # the stream ended in the air: at most the take-off level
        return np.minimum(raw, left)
    if left is None:  # the stream started in the air
        left = right
    chord = np.minimum(left + (right - left) * u, raw)
    landing = np.minimum(raw, right)
    return weight * chord + (1.0 - weight) * landing


class AirborneBridge:
    """The lift-off test, the spans and their bridges of one stream.

    Parameters
    ----------
    mu_per_ms : float
        The car's ``mu/ms`` (:func:`airborne_ratio`).
    fs : float
        Sample rate, Hz.
    latency : int
        The linear-phase high-pass's latency ``M`` in samples (rows lag the raw road by it).
    bridge : bool
        Whether to bridge the spans (False: only mark and count them).
    margin_s : float
        Seconds either side of the airborne samples that a span covers
        (:data:`BRIDGE_MARGIN_S`).

    Attributes
    ----------
    airborne_samples : int
        Samples found airborne (before the margin).
    span_samples : int
        Samples in closed spans (with the margin): bridged, unless ``bridge`` is False.
    unbridged_samples : int
        Samples of spans whose rows were written before the span ended (open longer than
        the lookahead): marked, not bridged.
    spans : int
        Spans closed so far.
    """

    def __init__(self, mu_per_ms: float, fs: float, latency: int, bridge: bool = True,
                 margin_s: float = BRIDGE_MARGIN_S) -> None:
        b = float(mu_per_ms)
        if not (math.isfinite(b) and b > 0):
            raise ValueError(f"mu/ms must be positive, got {mu_per_ms!r}")
        self.b = b
        static = (1.0 + b) * GRAVITY
        self._static = static
        self._threshold = LOAD_MARGIN * static
        self.margin = round(margin_s * fs)
        if not 0 <= self.margin < latency // 2:
            raise ValueError(f"the margin must be within 0 and half the latency "
                             f"({latency} samples), got {self.margin} samples")
        # A span closes once its right edge (``margin`` after its last airborne sample) is
        # known clean (``margin`` more) and in the filter's history (one more).
        self._gap = 2 * self.margin + 2
        self.latency = int(latency)
        self.bridge = bool(bridge)
        self.index = 0  # absolute index of the next sample
        self.open_start: int | None = None
        self.last_air = -1
        self.left: float | None = None
        self.closed: list[list[int]] = []  # [start, end] of closed spans rows still need
        self.airborne_samples = 0
        self.span_samples = 0
        self.unbridged_samples = 0
        self.spans = 0

    # -- the test ------------------------------------------------------------------------
    def flags(self, accel: np.ndarray) -> np.ndarray:
        """Airborne samples of a block ``(n, 2)`` (the arithmetic of
        :func:`~road_env.calibration.liftoff.airborne_mask`, noise 0)."""
        contact = self._static + accel[:, 0] + self.b * accel[:, 1]
        return contact <= self._threshold

    def _flag(self, values: list[float]) -> bool:
        return self._static + values[0] + self.b * values[1] <= self._threshold

    # -- filtering -----------------------------------------------------------------------
    def block(self, road: np.ndarray, accel: np.ndarray, fir: Any) -> np.ndarray:
        """The high-passed block: ``fir.block`` cut where spans close, each bridged there."""
        flags = self.flags(accel)
        n, k0 = road.size, self.index
        if self.open_start is None and not flags.any():
            self.index += n
            return fir.block(road)
        self.airborne_samples += int(np.count_nonzero(flags))
        edges = np.diff(np.concatenate([[False], flags, [False]]).astype(np.int8))
        starts = np.flatnonzero(edges == 1) + k0
        ends = np.flatnonzero(edges == -1) - 1 + k0
        gap = self._gap
        closes: list[tuple[int, int, int, float | None]] = []
        history: np.ndarray | None = None
        for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
            if self.open_start is not None and start < self.last_air + gap:
                self.last_air = end  # the spans meet: one span
                continue
            if self.open_start is not None:
                closes.append((self.last_air + gap, self.open_start, self.last_air, self.left))
            self.open_start = max(start - self.margin, 0)
            anchor = self.open_start - 1
            if anchor < 0:
                self.left = None
            elif anchor >= k0:
                self.left = float(road[anchor - k0])
            else:  # in the history, untouched by any bridge (outside every span)
                if history is None:
                    history = fir.history()
                self.left = float(history[history.size - (k0 - anchor)])
            self.last_air = end
        if self.open_start is not None and self.last_air + gap < k0 + n:
            closes.append((self.last_air + gap, self.open_start, self.last_air, self.left))
            self.open_start, self.left = None, None
        pieces, first = [], 0
        for close, start, last_air, left in closes:
            pieces.append(fir.block(road[first:close - k0]))
            first = close - k0
            self._close(fir, close, start, last_air + self.margin, left)
        pieces.append(fir.block(road[first:]))
        self.index += n
        return np.concatenate(pieces)

    def step(self, road: float, values: list[float], fir: Any) -> float:
        """One sample: the same decisions as :meth:`block`."""
        k = self.index
        flag = self._flag(values)
        if self.open_start is not None and k == self.last_air + self._gap:
            self._close(fir, k, self.open_start, self.last_air + self.margin, self.left)
            self.open_start, self.left = None, None
        if flag:
            self.airborne_samples += 1
            if self.open_start is None:
                self.open_start = max(k - self.margin, 0)
                anchor = self.open_start - 1
                if anchor < 0:
                    self.left = None
                else:
                    history = fir.history()
                    self.left = float(history[history.size - (k - anchor)])
            self.last_air = k
        self.index += 1
        return fir.step(road)

    def _count(self, close: int, start: int, end: int) -> int:
        """Count span ``start..end``, closed before sample ``close``; its length."""
        count = end - start + 1
        self.spans += 1
        self.span_samples += count
        # Rows up to close - 1 - latency are written: those of the span saw no bridge.
        self.unbridged_samples += max(0, min(end, close - 1 - self.latency) - start + 1)
        self.closed.append([start, end])
        return count

    def _close(self, fir: Any, close: int, start: int, end: int, left: float | None
               ) -> None:
        """Span ``start..end`` ended; sample ``close`` is next into the filter: bridge the
        span in the filter's history (whatever of it the history still holds)."""
        count = self._count(close, start, end)
        if not self.bridge:
            return
        history = fir.history()
        first = close - history.size  # absolute index of history[0]
        right = float(history[end + 1 - first])
        lo = max(start, first)
        u = (np.arange(lo, end + 1) - start + 1) / (count + 1)
        history[lo - first:end + 1 - first] = bridge_fill(
            history[lo - first:end + 1 - first], u, left, right)
        fir.set_history(history)

    def finish(self, fir: Any, last: float) -> float:
        """End of stream: close an open span, bridged to the landing if the history holds
        it, else held at most at the take-off level; return the value the filter is then
        to be held at (``last``, or the span's bridge)."""
        if self.open_start is None:
            return last
        start, end = self.open_start, min(self.last_air + self.margin, self.index - 1)
        left, self.open_start, self.left = self.left, None, None
        if end < self.index - 1:  # the landing's clean edge is in the history
            self._close(fir, self.index, start, end, left)
            return last
        self._count(self.index, start, end)
        if not self.bridge or left is None:
            return last
        history = fir.history()
        first = self.index - history.size
        lo = max(start, first)
        history[lo - first:] = bridge_fill(history[lo - first:], np.zeros(end + 1 - lo),
                                           left, None)
        fir.set_history(history)
        return float(min(last, left))

    # -- the output column ---------------------------------------------------------------
    def column(self, first: int, count: int) -> np.ndarray:
        """0/1 for rows ``first .. first + count - 1`` (sample indices): in a span."""
        marks = np.zeros(count)
        stop = first + count
        spans = list(self.closed)
        if self.open_start is not None:
            spans.append([self.open_start, self.last_air + self.margin])
        for start, end in spans:
            lo, hi = max(start, first), min(end + 1, stop)
            if lo < hi:
                marks[lo - first:hi - first] = 1.0
        # Rows before `stop` are written: spans ending before it are no longer needed.
        self.closed = [span for span in self.closed if span[1] >= stop]
        return marks

    def mark(self, row: int) -> float:
        """0/1 for one row (the lean per-sample path of :meth:`column`)."""
        closed = self.closed
        while closed and closed[0][1] < row:
            closed.pop(0)
        if closed and closed[0][0] <= row:
            return 1.0
        if self.open_start is not None and self.open_start <= row <= self.last_air + self.margin:
            return 1.0
        return 0.0

    # -- state ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The carried state as plain JSON data."""
        return {"bridge": self.bridge, "open_start": self.open_start,
                "last_air": self.last_air, "left": self.left,
                "spans_held": [list(span) for span in self.closed],
                "airborne_samples": self.airborne_samples, "span_samples": self.span_samples,
                "unbridged_samples": self.unbridged_samples, "spans": self.spans}

    def load_state(self, state: dict, n_samples: int) -> None:
        """Continue from a :meth:`state_dict` (validated by
        :func:`road_env.runtime.state.validate_state`) after ``n_samples`` samples."""
        self.bridge = state["bridge"]
        self.open_start = state["open_start"]
        self.last_air = state["last_air"]
        self.left = state["left"]
        self.closed = [list(span) for span in state["spans_held"]]
        for name in ("airborne_samples", "span_samples", "unbridged_samples", "spans"):
            setattr(self, name, state[name])
        self.index = n_samples

    def summary(self, n_samples: int) -> str:
        """The share in words, for the runtime's summary, e.g. ``"airborne 1.22 % of the
        samples (366 in 41 spans, bridged)"``."""
        share = 100.0 * self.airborne_samples / n_samples if n_samples else 0.0
        spans = f"{self.spans} span" + ("" if self.spans == 1 else "s")
        text = f"airborne {share:.2f} % of the samples ({self.airborne_samples} in {spans}"
        if self.margin:
            text += f"; {self.span_samples} samples with the {self.margin}-sample margin"
        text += ", bridged" if self.bridge else ", marked, not bridged"
        if self.unbridged_samples:
            text += (f"; {self.unbridged_samples} of them in spans longer than the "
                     f"{self.latency}-sample lookahead, written before the span ended: not "
                     "bridged")
        return text + ")"
