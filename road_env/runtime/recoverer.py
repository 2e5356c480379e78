"""The streaming recoverer: accelerometer samples in, high-passed road elevation out.

Pipeline per sample ``k`` (time ``t[k]``, accelerations ``r[k]``, speed ``v[k]``):

1. checks (finite values, time step ``1 / sample_rate_hz`` within ``rate_tolerance``);
2. the exact first-order-hold observer from the gain file, from rest, exactly as the
   offline :meth:`road_env.RecoveryObserver.recover` (same discretisation, carried state);
   for a ``"tyre-force"`` gain file the tyre-force recovery instead, exactly as
   :meth:`road_env.TyreForceRecovery.recover` (:mod:`road_env.runtime.tyre_force_stage`);
3. the high-pass of the file's ``filter.mode``: ``"linear-phase"`` (the zero-phase
   Butterworth's central taps, :mod:`road_env.linear_phase`; the output describing sample
   ``k`` is produced when sample ``k + latency_samples`` arrives) or ``"causal"`` (the
   Butterworth forward, from rest, no latency);
4. with an adaptive policy: every ``policy.window_s`` seconds the features of the window
   just completed choose new gains, which apply from the next sample on; the observer's
   physical state carries over unchanged (no restart).

Every output row is ``(time, road)``: the time of the road sample it describes and its
elevation in metres. The output does not depend on how the stream is cut into chunks.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from road_env.features import window_features
from road_env.gainfile import GainFile, atomic_write_text, check_stable
from road_env.linear_phase import linear_phase_taps
from road_env.observer import RecoveryObserver
from road_env.runtime.stream_filters import StreamingFIR, StreamingSOS
from road_env.runtime.tyre_force_stage import TyreForceStage

__all__ = ["STATE_FORMAT", "STATE_VERSION", "BadSampleError", "StreamingRecoverer"]

STATE_FORMAT = "road-env-runtime-state"
STATE_VERSION = 1
BAD_SAMPLE_MODES = ("raise", "hold")
#: Samples per piece of the observer's block recursion: small enough to stay in cache and
#: for OpenBLAS to keep its matrix products on one thread (with 65536, it threads them and
#: a busy machine runs four times slower), large enough to amortise the calls.
_PIECE = 1 << 14
_EMPTY = np.empty((0, 2))
_EMPTY.setflags(write=False)


class BadSampleError(ValueError):
    """A sample the recoverer refuses (``on_bad="raise"``).

    Attributes
    ----------
    rows : numpy.ndarray
        ``(k, 2)`` rows the good samples before it produced: nothing is lost. The
        recoverer stops just before the bad sample (it consumed nothing of it): push a
        corrected sample in its place, and the samples after it, to go on.
    index : int
        Position of the bad sample in the whole stream (0-based).
    reason : str
        What is wrong with it.
    """

    def __init__(self, index: int, reason: str, rows: np.ndarray) -> None:
        super().__init__(f"bad sample {index}: {reason}")
        self.index = index
        self.reason = reason
        self.rows = rows


@dataclass
class _ObserverStage:
    """The observer of one set of gains, as a carried discrete recursion."""

    gains: np.ndarray  # [G, H...]
    h: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    d: float
    bd1: np.ndarray
    system: Any  # FOHSystem
    feedthrough: np.ndarray | None = None  # the observer's road is its state's output only

    @classmethod
    def build(cls, gain_file: GainFile, gains: np.ndarray) -> _ObserverStage:
        observer = RecoveryObserver(gain_file.model, float(gains[0]), gains[1:])
        if not observer.is_stable:
            check_stable(observer, gain_file.sample_rate_hz, "gains")  # raises
        system = observer.simulator(gain_file.sample_rate_hz)
        disc = system.discrete
        check_stable(observer, gain_file.sample_rate_hz, "gains", ad=disc.A)
        return cls(np.array(gains, dtype=float), observer.H, disc.A, disc.B, disc.C[0],
                   float(disc.D[0]), system.bd1, system)


def _build_stage(gain_file: GainFile, gains: np.ndarray) -> Any:
    """The stage of the gain file's recovery structure for parameters ``gains``."""
    if gain_file.method == "tyre-force":
        return TyreForceStage.build(gain_file, gains)
    return _ObserverStage.build(gain_file, gains)


class StreamingRecoverer:
    """Recover the road from a stream of accelerometer samples.

    Parameters
    ----------
    gain_file : GainFile
        Gains, vehicle model, sample rate, high-pass and (optionally) adaptive policy.
    on_bad : {"raise", "hold"}
        ``"raise"`` (default): a bad sample raises :class:`BadSampleError` after the good
        samples before it were processed (their rows are in the error). ``"hold"``: a bad
        value is replaced by the last good value of its column (0 before the first; the
        observer starts at rest), a bad time by the previous time plus ``1 / fs``, and
        :attr:`repaired` counts the repaired samples. (A non-finite time on the stream's
        very first sample has nothing to hold and raises. A clock that jumps for good
        makes every later sample a repaired one: the count shows it.)
    rate_tolerance : float
        Relative tolerance on the time step: each ``t[k] - t[k-1]`` must lie within
        ``(1 +- rate_tolerance) / sample_rate_hz``. 1 % by default. Steps outside (time
        going backwards or standing still, gaps, another sample rate) are bad samples.

    Notes
    -----
    Memory is constant: the state is the observer's state, the high-pass history
    (``2 * latency_samples`` samples) and, with a policy, one feature window. Not
    thread-safe: one recoverer per stream, used by one thread at a time.
    """

    def __init__(self, gain_file: GainFile, *, on_bad: str = "raise",
                 rate_tolerance: float = 0.01) -> None:
        if on_bad not in BAD_SAMPLE_MODES:
            raise ValueError(f"on_bad must be one of {list(BAD_SAMPLE_MODES)}, got {on_bad!r}")
        if not (math.isfinite(rate_tolerance) and 0 < rate_tolerance < 1):
            raise ValueError(f"rate_tolerance must be in (0, 1), got {rate_tolerance!r}")
        self.gain_file = gain_file
        self.on_bad = on_bad
        self.rate_tolerance = float(rate_tolerance)
        self.fs = gain_file.sample_rate_hz
        self.dt = 1.0 / self.fs
        self._dt_low = self.dt * (1.0 - rate_tolerance)
        self._dt_high = self.dt * (1.0 + rate_tolerance)
        self.columns = gain_file.sensor_columns
        self.n_sensors = len(self.columns)
        self.policy = gain_file.policy
        self.latency_samples = gain_file.filter.latency_samples
        if gain_file.filter.mode == "linear-phase":
            self._filter: StreamingFIR | StreamingSOS = StreamingFIR(
                linear_phase_taps(gain_file.highpass, self.fs, self.latency_samples))
        else:
            self._filter = StreamingSOS(gain_file.highpass.sos(self.fs))
        latency = self.latency_samples
        self._times = np.zeros(2 * latency)  # ring of the last `latency` input times
        self._time_pos = 0
        self._observer = _build_stage(gain_file, gain_file.parameters)
        self._xi = np.zeros(self._observer.A.shape[0])  # set at the first sample (from rest)
        self._started = False
        self._pending: _ObserverStage | None = None
        if self.policy is not None:
            self.window_samples = round(self.policy.window_s * self.fs)
            self._window_accel = np.zeros((self.window_samples, self.n_sensors))
            self._window_speed = np.zeros(self.window_samples)
        else:
            self.window_samples = 0
        self._fill = 0
        self.n_samples = 0
        self.n_rows = 0
        self.repaired = 0
        self.switches = 0
        self.rejected_switches = 0
        self._t_last: float | None = None
        self._last_good = [0.0] * self.n_sensors
        self._last_speed = 0.0
        self._road_last = 0.0
        self.closed = False

    # -- properties ----------------------------------------------------------------------
    @property
    def latency_s(self) -> float:
        """Latency of the output in seconds (``latency_samples / sample_rate_hz``)."""
        return self.latency_samples / self.fs

    @property
    def gains(self) -> np.ndarray:
        """The parameters in use, ``[G, H...]`` (``[a, b, leak]`` for a tyre-force file;
        after a pending switch, the new ones)."""
        stage = self._pending if self._pending is not None else self._observer
        return stage.gains.copy()

    # -- input ---------------------------------------------------------------------------
    def push(self, accel: np.ndarray, times: np.ndarray | None = None,
             speed: np.ndarray | None = None) -> np.ndarray:
        """Feed samples; return the road rows they complete.

        Parameters
        ----------
        accel : array_like
            ``(n, n_sensors)`` accelerations in m/s^2, columns in the order of
            :attr:`columns` (``sprung_accel``, ``unsprung_accel``). ``n`` may be 0 or 1.
        times : array_like, optional
            ``(n,)`` sample times in seconds; by default the stream's clock continues
            (from 0) at ``1 / sample_rate_hz``.
        speed : array_like, optional
            ``(n,)`` vehicle speed in m/s; required when the gain file holds a policy
            (the features use the window's mean speed), ignored otherwise.

        Returns
        -------
        numpy.ndarray
            ``(k, 2)``: columns time (s, of the road sample) and road elevation (m).

        Raises
        ------
        BadSampleError
            For a bad sample when ``on_bad="raise"``.
        ValueError
            For arrays of the wrong shape (always), or a missing speed.
        """
        if self.closed:
            raise ValueError("the stream is finished; make a new StreamingRecoverer")
        accel = np.asarray(accel, dtype=float)
        if accel.ndim != 2 or accel.shape[1] != self.n_sensors:
            raise ValueError(f"accel must have shape (n, {self.n_sensors}) for columns "
                             f"{', '.join(self.columns)}, got {accel.shape}")
        n = accel.shape[0]
        if times is None:
            start = -self.dt if self._t_last is None else self._t_last
            times = start + self.dt * np.arange(1, n + 1)
        else:
            times = np.asarray(times, dtype=float).reshape(-1)
            if times.shape != (n,):
                raise ValueError(f"times must have {n} entries (one per sample), "
                                 f"got {times.shape}")
        if self.policy is not None:
            if speed is None:
                raise ValueError("this gain file holds an adaptive policy: pass the speed "
                                 "(m/s) of every sample")
            speed = np.asarray(speed, dtype=float).reshape(-1)
            if speed.shape != (n,):
                raise ValueError(f"speed must have {n} entries, got {speed.shape}")
        if n == 1:
            return self._push_one(accel[0].tolist(), float(times[0]),
                                  None if speed is None else float(speed[0]))
        if n == 0:
            return _EMPTY.copy()
        bad = self._first_bad(accel, times, speed)
        if bad is not None:
            if self.on_bad == "raise":
                rows = self._process(accel[:bad], times[:bad], _head(speed, bad))
                raise BadSampleError(self.n_samples, self._reason(
                    accel[bad], times[bad], None if speed is None else speed[bad]), rows)
            accel, times, speed = self._repair(accel, times, speed, bad)
        return self._process(accel, times, speed)

    def finish(self) -> np.ndarray:
        """End of stream: the last ``latency_samples`` rows, the input held at its end.

        The linear-phase filter needs samples after the last one; they are taken equal to
        the last recovered road value. The recoverer accepts no more samples afterwards.
        """
        if self.closed:
            return _EMPTY.copy()
        self.closed = True
        latency = self.latency_samples
        if latency == 0 or self.n_samples == 0:
            return _EMPTY.copy()
        filtered = self._filter.block(np.full(latency, self._road_last))
        count = min(latency, self.n_samples)
        times = self._ordered_times()[latency - count:]
        self.n_rows += count
        return np.column_stack([times, filtered[latency - count:]])

    # -- checks and repairs --------------------------------------------------------------
    def _first_bad(self, accel: np.ndarray, times: np.ndarray,
                   speed: np.ndarray | None) -> int | None:
        """Index of the first bad sample of a chunk, or None."""
        # Fast path: one reduction each (a NaN poisons the sum and the min/max of steps).
        steps = np.diff(times)
        first_ok = self._t_last is None or (
            self._dt_low <= times[0] - self._t_last <= self._dt_high)
        if (first_ok and math.isfinite(times[0]) and math.isfinite(float(accel.sum()))
                and steps.min() >= self._dt_low and steps.max() <= self._dt_high
                and (speed is None or (math.isfinite(float(speed.sum()))
                                       and speed.min() >= 0))):
            return None
        good = np.isfinite(accel).all(axis=1) & np.isfinite(times)
        steps = np.diff(times, prepend=np.nan if self._t_last is None else self._t_last)
        ok_step = (steps >= self._dt_low) & (steps <= self._dt_high)
        if self._t_last is None:
            ok_step[0] = True
        good &= ok_step
        if speed is not None:
            good &= np.isfinite(speed) & (speed >= 0)
        if good.all():
            return None
        return int(np.argmin(good))

    def _reason(self, values: np.ndarray, t: float, v: float | None,
                t_last: float | None = None) -> str:
        t_last = self._t_last if t_last is None else t_last
        t = float(t)
        v = None if v is None else float(v)
        for name, value in zip(self.columns, np.asarray(values, dtype=float).tolist(),
                               strict=True):
            if not math.isfinite(value):
                return f"{name} is {value}"
        if not math.isfinite(t):
            return f"time is {t}"
        if t_last is not None:
            step = t - t_last
            if step <= 0:
                return f"time {t!r} s does not advance from {t_last!r} s"
            if not self._dt_low <= step <= self._dt_high:
                return (f"time step {step:.6g} s disagrees with the gain file's "
                        f"{self.fs:g} Hz ({self.dt:.6g} s +- {self.rate_tolerance:.0%})")
        if v is not None and not (math.isfinite(v) and v >= 0):
            return f"speed is {v} (must be finite and >= 0 m/s)"
        return "bad sample"

    def _repair(self, accel: np.ndarray, times: np.ndarray, speed: np.ndarray | None,
                first: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Hold mode: replace bad values from ``first`` on, one sample at a time."""
        accel, times = accel.copy(), times.copy()
        speed = None if speed is None else speed.copy()
        last = list(self._last_good) if first == 0 else accel[first - 1].tolist()
        t_last = self._t_last if first == 0 else float(times[first - 1])
        v_last = self._last_speed if (first == 0 or speed is None) else float(speed[first - 1])
        for k in range(first, accel.shape[0]):
            row, t = accel[k], float(times[k])
            repaired = False
            for j in range(self.n_sensors):
                if math.isfinite(row[j]):
                    last[j] = float(row[j])
                else:
                    row[j] = last[j]
                    repaired = True
            if t_last is None:
                if not math.isfinite(t):
                    raise BadSampleError(self.n_samples + k, f"time is {t} at the stream's "
                                         "start: nothing to hold", _EMPTY.copy())
            elif not (math.isfinite(t) and self._dt_low <= t - t_last <= self._dt_high):
                t = t_last + self.dt
                times[k] = t
                repaired = True
            t_last = t
            if speed is not None:
                if math.isfinite(speed[k]) and speed[k] >= 0:
                    v_last = float(speed[k])
                else:
                    speed[k] = v_last
                    repaired = True
            self.repaired += repaired
        return accel, times, speed

    # -- the pipeline --------------------------------------------------------------------
    def _process(self, accel: np.ndarray, times: np.ndarray, speed: np.ndarray | None
                 ) -> np.ndarray:
        """Block path for good samples."""
        n = accel.shape[0]
        if n == 0:
            return _EMPTY.copy()
        road = np.empty(n)
        i = 0
        while i < n:
            stop = min(n, i + _PIECE)
            if self.policy is not None:
                stop = min(stop, i + self.window_samples - self._fill)
            segment = accel[i:stop]
            if self._pending is not None:
                self._switch(segment[0])
            stage = self._observer
            q = segment @ stage.h
            if not self._started:  # from rest: physical state 0 at the first sample
                self._xi = stage.system.shifted_state(None, q[0])
                self._started = True
            y, self._xi = stage.system.discrete.simulate(q, self._xi)
            road[i:stop] = y[0]
            if stage.feedthrough is not None:
                road[i:stop] += segment @ stage.feedthrough
            if self.policy is not None:
                count = stop - i
                self._window_accel[self._fill:self._fill + count] = segment
                self._window_speed[self._fill:self._fill + count] = speed[i:stop]
                self._fill += count
                if self._fill == self.window_samples:
                    self._decide()
            i = stop
        self._road_last = float(road[-1])
        self._t_last = float(times[-1])
        self._last_good = accel[-1].tolist()
        if speed is not None:
            self._last_speed = float(speed[-1])
        filtered = self._filter.block(road)
        return self._rows(times, filtered)

    def _rows(self, times: np.ndarray, filtered: np.ndarray) -> np.ndarray:
        """Pair filter outputs with the times of the road samples they describe."""
        n, latency = times.size, self.latency_samples
        start_index = self.n_samples
        self.n_samples += n
        if latency == 0:
            self.n_rows += n
            return _pair(times, filtered)
        all_times = np.concatenate([self._ordered_times(), times])
        tail = all_times[-latency:]
        self._times[:latency] = tail
        self._times[latency:] = tail
        self._time_pos = 0
        skip = max(0, latency - start_index)  # outputs for times before the stream's start
        if skip >= n:
            return _EMPTY.copy()
        self.n_rows += n - skip
        return _pair(all_times[skip:n], filtered[skip:])

    def _ordered_times(self) -> np.ndarray:
        latency = self.latency_samples
        return self._times[self._time_pos:self._time_pos + latency]

    def _push_one(self, values: list[float], t: float, v: float | None) -> np.ndarray:
        """Lean path for one sample: Python floats and small vectors."""
        t_last = self._t_last
        ok = all(math.isfinite(x) for x in values) and math.isfinite(t)
        if ok and t_last is not None:
            ok = self._dt_low <= t - t_last <= self._dt_high
        if ok and v is not None:
            ok = math.isfinite(v) and v >= 0
        if not ok:
            if self.on_bad == "raise":
                raise BadSampleError(self.n_samples, self._reason(np.array(values), t, v),
                                     _EMPTY.copy())
            accel, times, speed = self._repair(np.array([values]), np.array([t]),
                                               None if v is None else np.array([v]), 0)
            values, t = accel[0].tolist(), float(times[0])
            v = None if speed is None else float(speed[0])
        if self._pending is not None:
            self._switch(np.array(values))
        stage = self._observer
        h = stage.h
        q = values[0] * h[0] if self.n_sensors == 1 else values[0] * h[0] + values[1] * h[1]
        if not self._started:
            self._xi = stage.system.shifted_state(None, q)
            self._started = True
        xi = self._xi
        road = float(stage.C @ xi) + stage.d * q
        if stage.feedthrough is not None:
            road += values[0] * stage.feedthrough[0] + values[1] * stage.feedthrough[1]
        self._xi = stage.A @ xi + stage.B * q
        if self.policy is not None:
            self._window_accel[self._fill] = values
            self._window_speed[self._fill] = v
            self._fill += 1
            if self._fill == self.window_samples:
                self._decide()
            self._last_speed = v
        self._road_last = road
        self._t_last = t
        self._last_good = values
        filtered = self._filter.step(road)
        index = self.n_samples
        self.n_samples += 1
        latency = self.latency_samples
        if latency == 0:
            self.n_rows += 1
            return np.array([[t, filtered]])
        pos = self._time_pos
        row_time = float(self._times[pos])  # the time of sample index - latency
        self._times[pos] = t
        self._times[pos + latency] = t
        pos += 1
        self._time_pos = 0 if pos == latency else pos
        if index < latency:
            return _EMPTY.copy()
        self.n_rows += 1
        return np.array([[row_time, filtered]])

    # -- adaptive gains ------------------------------------------------------------------
    def _decide(self) -> None:
        """End of a feature window: let the policy choose the gains for the next one."""
        self._fill = 0
        policy = self.policy
        current = self._observer.gains
        features = window_features(policy.features, self._window_accel.T, self.fs,
                                   float(np.mean(self._window_speed)),
                                   policy.bounds.to_unit(current))
        gains = policy.gains(features)
        try:
            stage = _build_stage(self.gain_file, gains)
        except ValueError:  # an unstable choice: keep the gains that work
            self.rejected_switches += 1
            return
        self._pending = stage

    def _switch(self, first_values: np.ndarray) -> None:
        """Apply a pending gain change at the sample whose accelerations are given.

        The physical state ``x[k] = xi + Bd1 q_old[k]`` is what carries over; the new
        internal state is ``x[k] - Bd1' q_new[k]`` (``FOHSystem.physical_state`` and
        ``shifted_state``).
        """
        old, new = self._observer, self._pending
        values = np.asarray(first_values, dtype=float)
        physical = old.system.physical_state(self._xi, values @ old.h)
        self._xi = new.system.shifted_state(physical, values @ new.h)
        self._observer, self._pending = new, None
        self.switches += 1

    # -- state ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The whole streaming state as plain JSON data (format ``road-env-runtime-state``).

        Fields: ``format``, ``version``, ``gain_file_sha256`` (which gain file it belongs
        to), ``on_bad``, ``rate_tolerance``, counters (``n_samples``, ``n_rows``,
        ``repaired``, ``switches``, ``rejected_switches``), ``closed``, ``t_last`` (or
        null), ``last_good``, ``last_speed``, ``road_last``, ``gains`` and
        ``pending_gains`` (or null), ``observer_state`` (internal FOH state ``xi``),
        ``filter_history`` (FIR: the last ``2 * latency`` recovered-road samples, oldest
        first; causal: the sections' state), ``times`` (the last ``latency`` input
        times), ``window_fill``, ``window_accel``, ``window_speed``.
        """
        return {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "gain_file_sha256": self.gain_file.fingerprint(),
            "on_bad": self.on_bad,
            "rate_tolerance": self.rate_tolerance,
            "n_samples": self.n_samples,
            "n_rows": self.n_rows,
            "repaired": self.repaired,
            "switches": self.switches,
            "rejected_switches": self.rejected_switches,
            "closed": self.closed,
            "t_last": self._t_last,
            "last_good": [float(x) for x in self._last_good],
            "last_speed": float(self._last_speed),
            "road_last": self._road_last,
            "gains": self._observer.gains.tolist(),
            "pending_gains": None if self._pending is None else self._pending.gains.tolist(),
            "observer_state": self._xi.tolist(),
            "filter_history": self._filter.history().tolist(),
            "times": self._ordered_times().tolist(),
            "window_fill": self._fill,
            "window_accel": (self._window_accel.tolist() if self.policy is not None else []),
            "window_speed": (self._window_speed.tolist() if self.policy is not None else []),
        }

    def save_state(self, path: str | os.PathLike) -> None:
        """Write :meth:`state_dict` as JSON, atomically."""
        atomic_write_text(path, json.dumps(self.state_dict()) + "\n")

    @classmethod
    def from_state(cls, gain_file: GainFile, state: dict | str | os.PathLike
                   ) -> StreamingRecoverer:
        """A recoverer that continues exactly where the saved one stopped.

        ``state`` is a :meth:`state_dict` or the path of a :meth:`save_state` file. It must
        belong to ``gain_file`` (same fingerprint).
        """
        where = "runtime state"
        if not isinstance(state, dict):
            where = str(state)
            try:
                state = json.loads(Path(state).read_text(encoding="utf-8"))
            except json.JSONDecodeError as error:
                raise ValueError(f"{where}: not valid JSON ({error})") from None
        try:
            return cls._restore(gain_file, state)
        except (KeyError, TypeError, IndexError) as error:
            raise ValueError(f"{where}: malformed state ({error!r})") from None
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None

    @classmethod
    def _restore(cls, gain_file: GainFile, state: dict) -> StreamingRecoverer:
        if state.get("format") != STATE_FORMAT or state.get("version") != STATE_VERSION:
            raise ValueError(f"not a {STATE_FORMAT} version {STATE_VERSION} file "
                             f"(format {state.get('format')!r}, version {state.get('version')!r})")
        if state["gain_file_sha256"] != gain_file.fingerprint():
            raise ValueError("the state was saved with another gain file")
        self = cls(gain_file, on_bad=state["on_bad"], rate_tolerance=state["rate_tolerance"])
        for name in ("n_samples", "n_rows", "repaired", "switches", "rejected_switches",
                     "closed"):
            setattr(self, name, state[name])
        self._t_last = state["t_last"]
        self._last_good = [float(x) for x in state["last_good"]]
        self._last_speed = float(state["last_speed"])
        self._road_last = float(state["road_last"])
        self._observer = _build_stage(gain_file, np.array(state["gains"], dtype=float))
        if state["pending_gains"] is not None:
            self._pending = _build_stage(gain_file, np.array(state["pending_gains"], dtype=float))
        xi = np.array(state["observer_state"], dtype=float)
        if xi.shape != self._xi.shape:
            raise ValueError(f"observer_state must have {self._xi.size} entries")
        self._xi = xi
        self._started = self.n_samples > 0
        self._filter.set_history(np.array(state["filter_history"], dtype=float))
        times = np.array(state["times"], dtype=float)
        if times.shape != (self.latency_samples,):
            raise ValueError(f"times must have {self.latency_samples} entries")
        self._times[:self.latency_samples] = times
        self._times[self.latency_samples:] = times
        self._fill = int(state["window_fill"])
        if self.policy is not None:
            self._window_accel[:] = np.array(state["window_accel"], dtype=float)
            self._window_speed[:] = np.array(state["window_speed"], dtype=float)
        return self


def _pair(times: np.ndarray, road: np.ndarray) -> np.ndarray:
    rows = np.empty((times.size, 2))
    rows[:, 0] = times
    rows[:, 1] = road
    return rows


def _head(values: np.ndarray | None, count: int) -> np.ndarray | None:
    return None if values is None else values[:count]
