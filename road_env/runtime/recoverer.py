"""The streaming recoverer: accelerometer samples in, high-passed road elevation out.

Pipeline per sample ``k`` (time ``t[k]``, accelerations ``r[k]``, speed ``v[k]``):

1. checks: every acceleration finite and within ``max_accel`` (1000 m/s^2 by default: a
   physical bound, beyond it a sample is bad like NaN), the speed within 0..400 m/s, the
   time within +-1e10 s and advancing by ``1 / sample_rate_hz`` within ``rate_tolerance``;
2. the recovery stage of the gain file's structure (:mod:`road_env.runtime.stages`: one
   interface, one module per structure), from rest: the exact first-order-hold observer,
   exactly as the offline :meth:`road_env.RecoveryObserver.recover` (same discretisation,
   carried state; :mod:`road_env.runtime.observer_stage`), or for a ``"tyre-force"`` gain
   file the tyre-force recovery, exactly as :meth:`road_env.TyreForceRecovery.recover`
   (:mod:`road_env.runtime.tyre_force_stage`), or for a ``"kalman"`` file the fixed-lag
   smoother, exactly as :meth:`road_env.FixedLagSmoother.smooth` delayed by its lag
   (:mod:`road_env.runtime.kalman_stage`; the lag is part of ``latency_samples``, and the
   high-pass below waits only the rest);
3. with both accelerometers in the linear-phase mode (tyre-force files, observer files
   of sensor set ``"both"``): the samples where the wheel is airborne found, and the raw
   road over each run of them bridged in the high-pass's history before its rows are
   written (:mod:`road_env.runtime.airborne`; no added latency, nothing changed where no
   sample is airborne); with ``airborne_column=True`` the rows gain a third column, 1.0
   in such a span;
4. the high-pass of the file's ``filter.mode``: ``"linear-phase"`` (the zero-phase
   Butterworth's central taps, :mod:`road_env.linear_phase`; the output describing sample
   ``k`` is produced when sample ``k + latency_samples`` arrives) or ``"causal"`` (the
   Butterworth forward, from rest, no latency);
5. with an adaptive policy: every ``policy.window_s`` seconds the features of the window
   just completed choose new gains, which apply from the next sample on; the observer's
   physical state carries over unchanged (no restart).

Every output row is ``(time, road)`` (``(time, road, airborne)`` with the column): the
time of the road sample it describes and its elevation in metres. The output does not
depend on how the stream is cut into chunks. Every output row is finite: the input
bounds, the stable observer and the validated state keep the arithmetic far from
overflow, and a last check refuses a non-finite row rather than write it.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from road_env.features import window_features
from road_env.gainfile import GainFile, atomic_write_text
from road_env.linear_phase import linear_phase_taps
from road_env.runtime.airborne import AirborneBridge, airborne_ratio
from road_env.runtime.stages import Stage, build_stage, stage_from_state
from road_env.runtime.stream_filters import StreamingFIR, StreamingSOS

__all__ = ["STATE_FORMAT", "STATE_VERSION", "BadSampleError", "StreamingRecoverer"]

STATE_FORMAT = "road-env-runtime-state"
STATE_VERSION = 3
#: State versions :meth:`StreamingRecoverer.from_state` reads (1: before the repair counts;
#: 2: before the lift-off bridge).
STATE_VERSIONS = (1, 2, 3)
BAD_SAMPLE_MODES = ("raise", "hold")
#: Default physical bound on |acceleration| (m/s^2): about 100 g, beyond any wheel or body.
DEFAULT_MAX_ACCEL = 1000.0
#: Bound on the speed column (m/s): beyond the land speed record.
MAX_SPEED = 400.0
#: Bound on |time| (s): Unix times fit, with the clock's resolution well below 1 ms.
MAX_TIME = 1e10
#: Default longest gap (s) that hold mode fills.
DEFAULT_MAX_GAP_S = 10.0
#: Most samples one gap fill inserts (memory stays bounded at any sample rate).
MAX_FILL_SAMPLES = 1 << 20
#: Consecutive samples with a repaired time after which hold mode refuses the clock.
CLOCK_RUN = 4
#: Kinds of repair in hold mode, as counted in :attr:`StreamingRecoverer.repairs`.
REPAIR_KINDS = ("held_values", "replaced_times", "dropped_duplicates", "filled_samples",
                "filled_gaps")


def _decimals(t: float) -> int | None:
    """Decimal places of ``repr(t)``, or None where it has an exponent."""
    text = repr(t)
    if "e" in text or "n" in text:
        return None
    return len(text.partition(".")[2])


def _fill_times(t_last: float, t_next: float, dt: float, count: int) -> np.ndarray:
    """Times of the ``count`` samples a gap fill inserts after ``t_last``: the expected
    clock, rounded to as few decimal places as its two neighbours are written with and
    the clock needs (so that ``1.118`` is not written ``1.1179999999999999`` between
    ``1.0`` and ``2.001``)."""
    times = t_last + dt * np.arange(1, count + 1)
    places = [_decimals(t_last), _decimals(t_next)]
    if None in places:
        return times
    # Fewest places, from the neighbours' on, that move no time by more than a
    # millionth of the interval ("1.0" and "2.0" around a 200 Hz gap need 3).
    for digits in range(max(places), 13):
        rounded = np.round(times, digits)
        if np.max(np.abs(rounded - times)) <= 1e-6 * dt:
            return rounded
    return times


#: Samples per piece of the observer's block recursion: small enough to stay in cache and
#: for OpenBLAS to keep its matrix products on one thread (with 65536, it threads them and
#: a busy machine runs four times slower), large enough to amortise the calls.
_PIECE = 1 << 14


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
    position : int or None
        Its row in the arrays given to the :meth:`StreamingRecoverer.push` that raised
        (differs from ``index`` once hold mode dropped or filled samples).
    """

    def __init__(self, index: int, reason: str, rows: np.ndarray,
                 position: int | None = None) -> None:
        super().__init__(f"bad sample {index}: {reason}")
        self.index = index
        self.reason = reason
        self.rows = rows
        self.position = position


class StreamingRecoverer:
    """Recover the road from a stream of accelerometer samples.

    Parameters
    ----------
    gain_file : GainFile
        Gains, vehicle model, sample rate, high-pass and (optionally) adaptive policy.
    on_bad : {"raise", "hold"}
        ``"raise"`` (default): a bad sample raises :class:`BadSampleError` after the good
        samples before it were processed (their rows are in the error). ``"hold"``: the
        sample is repaired and counted in :attr:`repairs` (per kind) and :attr:`repaired`:

        * a bad value (non-finite, beyond ``max_accel``, a speed outside 0..400 m/s) takes
          the last good value of its column (0 before the first; the observer starts at
          rest): ``held_values``;
        * a time repeating the previous one (within ``rate_tolerance`` of a sample
          interval): the line is dropped, ``dropped_duplicates``;
        * a time a whole number ``k >= 2`` of intervals on (within the tolerance), up to
          ``max_gap_s``: the ``k - 1`` missing samples are filled at the expected clock with
          the held values (``filled_samples``, ``filled_gaps``), then the stream goes on at
          the input's own times;
        * any other bad time (non-finite, backwards, off the clock, a longer jump): the
          expected time, previous plus ``1 / fs``: ``replaced_times``.

        The clock itself is never repaired line by line: after ``CLOCK_RUN`` (4) samples
        in a row whose time needed repair (another sample rate, a clock that jumped for
        good) a :class:`BadSampleError` is raised in hold mode too. So is a non-finite time
        on the stream's very first sample (nothing to hold).
    rate_tolerance : float
        Relative tolerance on the time step: each ``t[k] - t[k-1]`` must lie within
        ``(1 +- rate_tolerance) / sample_rate_hz``. 1 % by default. Steps outside (time
        going backwards or standing still, gaps, another sample rate) are bad samples.
    max_accel : float
        Physical bound on |acceleration| in m/s^2 (default 1000, about 100 g): a larger
        value is a bad sample, like NaN.
    max_gap_s : float
        Longest gap hold mode fills, in seconds (default 10; at most ``MAX_FILL_SAMPLES``,
        2^20, samples).
    bridge : bool
        With both accelerometers in the linear-phase mode (tyre-force files, observer
        files of sensor set ``"both"``): bridge the spans where the wheel is airborne
        before the high-pass (default; :mod:`road_env.runtime.airborne`). False: only
        find and count them. Nothing changes where no sample is airborne.
    airborne_column : bool
        Rows get a third column, 1.0 where the sample is in an airborne span (with its
        margin) and 0.0 elsewhere. Needs the lift-off test (:attr:`detects_airborne`):
        a ValueError otherwise. Default False: rows ``(time, road)`` as before.

    Notes
    -----
    Memory is constant: the state is the observer's state, the high-pass history
    (``2 * latency_samples`` samples) and, with a policy, one feature window. Not
    thread-safe: one recoverer per stream, used by one thread at a time.
    """

    def __init__(self, gain_file: GainFile, *, on_bad: str = "raise",
                 rate_tolerance: float = 0.01, max_accel: float = DEFAULT_MAX_ACCEL,
                 max_gap_s: float = DEFAULT_MAX_GAP_S, bridge: bool = True,
                 airborne_column: bool = False) -> None:
        if on_bad not in BAD_SAMPLE_MODES:
            raise ValueError(f"on_bad must be one of {list(BAD_SAMPLE_MODES)}, got {on_bad!r}")
        if not (isinstance(rate_tolerance, (int, float)) and math.isfinite(rate_tolerance)
                and 0 < rate_tolerance < 0.5):
            raise ValueError(f"rate_tolerance must be in (0, 0.5), got {rate_tolerance!r}")
        if not (isinstance(max_accel, (int, float)) and math.isfinite(max_accel)
                and 0 < max_accel <= 1e9):
            raise ValueError(f"max_accel must be in (0, 1e9] m/s^2, got {max_accel!r}")
        if not (isinstance(max_gap_s, (int, float)) and math.isfinite(max_gap_s)
                and 0 <= max_gap_s <= 3600):
            raise ValueError(f"max_gap_s must be in [0, 3600] s, got {max_gap_s!r}")
        self.gain_file = gain_file
        self.on_bad = on_bad
        self.rate_tolerance = float(rate_tolerance)
        self.max_accel = float(max_accel)
        self.max_gap_s = float(max_gap_s)
        self.fs = gain_file.sample_rate_hz
        self.dt = 1.0 / self.fs
        self._dt_low = self.dt * (1.0 - rate_tolerance)
        self._dt_high = self.dt * (1.0 + rate_tolerance)
        self._max_gap_samples = min(int(self.max_gap_s * self.fs), MAX_FILL_SAMPLES)
        self.columns = gain_file.sensor_columns
        self.n_sensors = len(self.columns)
        self.policy = gain_file.policy
        self.latency_samples = gain_file.filter.latency_samples
        self._stage: Stage = build_stage(gain_file, gain_file.parameters)
        # The stage's own lag is part of the output latency: the high-pass waits the rest.
        self._filter_latency = self.latency_samples - self._stage.latency_samples
        if gain_file.filter.mode == "linear-phase":
            self._filter: StreamingFIR | StreamingSOS = StreamingFIR(
                linear_phase_taps(gain_file.highpass, self.fs, self._filter_latency))
        else:
            self._filter = StreamingSOS(gain_file.highpass.sos(self.fs))
        ratio = airborne_ratio(gain_file) if self._stage.latency_samples == 0 else None
        self._bridge = (None if ratio is None else
                        AirborneBridge(ratio, self.fs, self._filter_latency, bridge=bridge))
        if airborne_column and self._bridge is None:
            raise ValueError("airborne_column needs the lift-off test: both accelerometers "
                             "(a tyre-force file, or an observer file of sensor set 'both'; "
                             "not a Kalman smoother file) and the linear-phase mode; this "
                             "gain file has sensors "
                             f"{gain_file.sensors!r}, method {gain_file.method!r}, mode "
                             f"{gain_file.filter.mode!r}")
        self.bridge = bool(bridge)
        self.airborne_column = bool(airborne_column)
        self._width = 3 if self.airborne_column else 2
        latency = self.latency_samples
        self._times = np.zeros(2 * latency)  # ring of the last `latency` input times
        self._time_pos = 0
        self._pending: Stage | None = None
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
        self.repairs = dict.fromkeys(REPAIR_KINDS, 0)
        self._clock_run = 0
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
    def detects_airborne(self) -> bool:
        """Whether the stream runs the lift-off test (both accelerometers, linear-phase)."""
        return self._bridge is not None

    @property
    def airborne_samples(self) -> int | None:
        """Samples found airborne so far (None without the lift-off test)."""
        return None if self._bridge is None else self._bridge.airborne_samples

    @property
    def airborne_share(self) -> float | None:
        """Share of the samples found airborne (None without the lift-off test)."""
        if self._bridge is None:
            return None
        return self._bridge.airborne_samples / self.n_samples if self.n_samples else 0.0

    def airborne_summary(self) -> str | None:
        """The lift-off counts in words, or None without the lift-off test."""
        return None if self._bridge is None else self._bridge.summary(self.n_samples)

    def _empty(self) -> np.ndarray:
        return np.empty((0, self._width))

    def _marked(self, first: int, rows: np.ndarray) -> np.ndarray:
        """``rows`` (rows ``first`` on), with the airborne column if asked for."""
        if not self.airborne_column:
            return rows
        return np.column_stack([rows, self._bridge.column(first, rows.shape[0])])

    @property
    def gains(self) -> np.ndarray:
        """The parameters in use, ``[G, H...]`` (``[a, b, leak]`` for a tyre-force file;
        after a pending switch, the new ones)."""
        stage = self._pending if self._pending is not None else self._stage
        return stage.gains.copy()

    @property
    def _xi(self) -> np.ndarray:
        """The stage's carried state (the observer's internal FOH state ``xi``)."""
        return self._stage.state()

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
            (the features use the window's mean speed), ignored (not even read)
            otherwise.

        Returns
        -------
        numpy.ndarray
            ``(k, 2)``: columns time (s, of the road sample) and road elevation (m).

        Raises
        ------
        BadSampleError
            For a bad sample when ``on_bad="raise"``, and in hold mode for a clock that
            does not match the sample rate (see the class docstring).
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
        if self.policy is None:
            speed = None  # documented as ignored: never checked, never a reason to refuse
        else:
            if speed is None:
                raise ValueError("this gain file holds an adaptive policy: pass the speed "
                                 "(m/s) of every sample")
            speed = np.asarray(speed, dtype=float).reshape(-1)
            if speed.shape != (n,):
                raise ValueError(f"speed must have {n} entries (one per sample), "
                                 f"got {speed.shape}")
        if n == 1:
            rows = self._push_one(accel[0].tolist(), float(times[0]),
                                  None if speed is None else float(speed[0]))
            if rows is not None:
                return rows
        if n == 0:
            return self._empty()
        bad = self._first_bad(accel, times, speed, self._t_last)
        if bad is None:
            self._clock_run = 0
            return self._process(accel, times, speed)
        if bad > 0:
            self._clock_run = 0
        if self.on_bad == "raise":
            rows = self._process(accel[:bad], times[:bad], _head(speed, bad))
            t_last = self._t_last
            raise BadSampleError(self.n_samples, self._reason(
                accel[bad], times[bad], None if speed is None else speed[bad], t_last),
                rows, bad)
        accel, times, speed, refusal = self._repair(accel, times, speed, bad)
        rows = self._process(accel, times, speed)
        if refusal is not None:
            position, reason = refusal
            raise BadSampleError(self.n_samples, reason, rows, position)
        return rows

    def finish(self) -> np.ndarray:
        """End of stream: the last ``latency_samples`` rows, the input held at its end.

        The linear-phase filter needs samples after the last one; they are taken equal to
        the last recovered road value. The recoverer accepts no more samples afterwards.
        """
        if self.closed:
            return self._empty()
        self.closed = True
        latency = self.latency_samples
        if latency == 0 or self.n_samples == 0:
            return self._empty()
        held = self._stage.flush(self._last_good)  # what the stage's lag still holds
        last = float(held[-1]) if held.size else self._road_last
        if self._bridge is not None:
            last = self._bridge.finish(self._filter, last)
        filtered = self._filter.block(np.concatenate(
            [held, np.full(self._filter_latency, last)]))
        count = min(latency, self.n_samples)
        times = self._ordered_times()[latency - count:]
        first = self.n_rows
        self.n_rows += count
        return _checked(self._marked(first, np.column_stack([times,
                                                             filtered[latency - count:]])))

    def repair_summary(self) -> str:
        """The repairs in words, e.g. ``"3 repaired (2 held values, 1 dropped duplicate)"``."""
        parts = [f"{count} {kind.replace('_', ' ')}" for kind, count in self.repairs.items()
                 if count]
        return f"{self.repaired} repaired" + (f" ({', '.join(parts)})" if parts else "")

    # -- checks and repairs --------------------------------------------------------------
    def _first_bad(self, accel: np.ndarray, times: np.ndarray, speed: np.ndarray | None,
                   t_last: float | None) -> int | None:
        """Index of the first bad sample of a chunk (after ``t_last``), or None."""
        if times.size == 0:
            return None
        # Fast path: a few reductions (NaN fails every comparison).
        bound = self.max_accel
        steps = np.diff(times)
        first_ok = t_last is None or (self._dt_low <= times[0] - t_last <= self._dt_high)
        if (first_ok and abs(times[0]) <= MAX_TIME and accel.max() <= bound
                and accel.min() >= -bound
                and (steps.size == 0 or (steps.min() >= self._dt_low
                                         and steps.max() <= self._dt_high))
                and (speed is None or (speed.min() >= 0 and speed.max() <= MAX_SPEED))):
            return None
        good = (np.abs(accel) <= bound).all(axis=1) & (np.abs(times) <= MAX_TIME)
        steps = np.diff(times, prepend=np.nan if t_last is None else t_last)
        ok_step = (steps >= self._dt_low) & (steps <= self._dt_high)
        if t_last is None:
            ok_step[0] = True
        good &= ok_step
        if speed is not None:
            good &= (speed >= 0) & (speed <= MAX_SPEED)
        if good.all():
            return None
        return int(np.argmin(good))

    def _bad_value(self, x: float) -> bool:
        return not -self.max_accel <= x <= self.max_accel

    def _reason(self, values: np.ndarray, t: float, v: float | None,
                t_last: float | None) -> str:
        """What is wrong with a sample, in words naming the column."""
        t = float(t)
        v = None if v is None else float(v)
        for name, value in zip(self.columns, np.asarray(values, dtype=float).tolist(),
                               strict=True):
            if not math.isfinite(value):
                return f"{name} is {value}"
            if self._bad_value(value):
                return (f"{name} is {value!r} m/s^2, beyond the physical bound of "
                        f"+-{self.max_accel:g} m/s^2 (max_accel, --max-accel)")
        if not math.isfinite(t):
            return f"time is {t}"
        if abs(t) > MAX_TIME:
            return f"time is {t!r} s, beyond +-{MAX_TIME:g} s"
        if t_last is not None:
            step = t - t_last
            if abs(step) <= self.rate_tolerance * self.dt:
                return f"time {t!r} s repeats the previous sample's {t_last!r} s"
            if step <= 0:
                return f"time {t!r} s does not advance from {t_last!r} s"
            if not self._dt_low <= step <= self._dt_high:
                k = round(step / self.dt)
                if k >= 2 and abs(step - k * self.dt) <= self.rate_tolerance * self.dt:
                    return (f"time jumps {step:.6g} s from {t_last!r} s: {k - 1} sample(s) "
                            f"missing at the gain file's {self.fs:g} Hz")
                return (f"time step {step:.6g} s disagrees with the gain file's "
                        f"{self.fs:g} Hz ({self.dt:.6g} s +- {self.rate_tolerance:.0%})")
        if v is not None and not 0 <= v <= MAX_SPEED:
            return f"speed is {v!r} (must be finite and within 0..{MAX_SPEED:g} m/s)"
        return "bad sample"

    def _repair(self, accel: np.ndarray, times: np.ndarray, speed: np.ndarray | None,
                first: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None,
                                     tuple[int, str] | None]:
        """Hold mode: the chunk repaired from its sample ``first`` on.

        Returns the repaired arrays (duplicates dropped, gaps filled: their length may
        differ) up to a sample hold mode refuses, and ``(position, reason)`` of that sample
        or None. Good stretches are copied whole; only bad samples take the Python loop.
        """
        n = accel.shape[0]
        pieces_a, pieces_t = [accel[:first]], [times[:first]]
        pieces_v = None if speed is None else [speed[:first]]
        prev = (list(self._last_good) if first == 0 else accel[first - 1].tolist())
        t_last = self._t_last if first == 0 else float(times[first - 1])
        v_last = self._last_speed if (first == 0 or speed is None) else float(speed[first - 1])
        tolerance = self.rate_tolerance * self.dt
        # Once per chunk: the samples that are not plainly good after their input
        # predecessor. Between two of them the input runs on its own clock and is copied
        # whole, so the Python loop below visits only suspects and their successors.
        input_steps = np.diff(times, prepend=np.nan)
        suspect = ~((np.abs(accel) <= self.max_accel).all(axis=1)
                    & (np.abs(times) <= MAX_TIME)
                    & (input_steps >= self._dt_low) & (input_steps <= self._dt_high))
        if speed is not None:
            suspect |= ~((speed >= 0) & (speed <= MAX_SPEED))
        suspects = np.flatnonzero(suspect).tolist()
        next_suspect = 0
        refusal = None
        k = first
        while k < n:
            row, t = accel[k].tolist(), float(times[k])
            v = None if speed is None else float(speed[k])
            filled, time_repaired = 0, False
            if t_last is None:
                if not abs(t) <= MAX_TIME:
                    refusal = (k, f"time is {t!r} at the stream's start: nothing to hold")
                    break
            else:
                step = t - t_last
                if self._dt_low <= step <= self._dt_high:
                    pass
                elif abs(step) <= tolerance:  # a repeated line
                    self.repairs["dropped_duplicates"] += 1
                    self.repaired += 1
                    k += 1
                    continue  # the next sample is checked against the same t_last
                else:
                    # A fill needs both times within MAX_TIME; a wilder step (even a
                    # finite one, 1e305 s) would overflow step / dt.
                    steps = round(step / self.dt) if abs(step) <= 2 * MAX_TIME else 0
                    if (abs(t) <= MAX_TIME and 2 <= steps <= self._max_gap_samples + 1
                            and abs(step - steps * self.dt) <= tolerance):
                        filled = steps - 1
                    else:
                        t = t_last + self.dt
                    time_repaired = True
                if time_repaired:
                    if self._clock_run + 1 >= CLOCK_RUN:
                        refusal = (k, self._reason(accel[k], times[k], v, t_last)
                                   + f", and so on {CLOCK_RUN} samples in a row: the input's "
                                   "clock does not match the gain file's sample rate "
                                   "(refused, not repaired line by line)")
                        break
                    self._clock_run += 1
                else:
                    self._clock_run = 0
            held = False
            for j, x in enumerate(row):
                if self._bad_value(x):
                    row[j] = prev[j]
                    held = True
            if v is not None and not 0 <= v <= MAX_SPEED:
                v = v_last
                held = True
            if filled:
                pieces_a.append(np.tile(prev, (filled, 1)))
                pieces_t.append(_fill_times(t_last, t, self.dt, filled))
                if pieces_v is not None:
                    pieces_v.append(np.full(filled, v_last))
                self.repairs["filled_samples"] += filled
                self.repairs["filled_gaps"] += 1
                self.repaired += filled
            elif time_repaired:
                self.repairs["replaced_times"] += 1
            if held:
                self.repairs["held_values"] += 1
            self.repaired += held or (time_repaired and not filled)
            pieces_a.append(np.array([row]))
            pieces_t.append(np.array([t]))
            if pieces_v is not None:
                pieces_v.append(np.array([v]))
            prev, t_last, v_last = row, t, v
            k += 1
            if t != float(times[k - 1]):
                continue  # retimed: the next sample's step is not its input step
            # On the input's clock again: copy up to the next suspect.
            while next_suspect < len(suspects) and suspects[next_suspect] < k:
                next_suspect += 1
            stop = suspects[next_suspect] if next_suspect < len(suspects) else n
            if stop > k:
                pieces_a.append(accel[k:stop])
                pieces_t.append(times[k:stop])
                if pieces_v is not None:
                    pieces_v.append(speed[k:stop])
                prev, t_last = accel[stop - 1].tolist(), float(times[stop - 1])
                v_last = v_last if speed is None else float(speed[stop - 1])
                self._clock_run = 0
                k = stop
        return (np.concatenate(pieces_a), np.concatenate(pieces_t),
                None if pieces_v is None else np.concatenate(pieces_v), refusal)

    # -- the pipeline --------------------------------------------------------------------
    def _process(self, accel: np.ndarray, times: np.ndarray, speed: np.ndarray | None
                 ) -> np.ndarray:
        """Block path for good samples."""
        n = accel.shape[0]
        if n == 0:
            return self._empty()
        road = np.empty(n)
        i = 0
        while i < n:
            stop = min(n, i + _PIECE)
            if self.policy is not None:
                stop = min(stop, i + self.window_samples - self._fill)
            segment = accel[i:stop]
            if self._pending is not None:
                self._switch(segment[0])
            road[i:stop] = self._stage.process(segment)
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
        if self._bridge is None:
            filtered = self._filter.block(road)
        else:
            filtered = self._bridge.block(road, accel, self._filter)
        return _checked(self._rows(times, filtered))

    def _rows(self, times: np.ndarray, filtered: np.ndarray) -> np.ndarray:
        """Pair filter outputs with the times of the road samples they describe."""
        n, latency = times.size, self.latency_samples
        start_index, first = self.n_samples, self.n_rows
        self.n_samples += n
        if latency == 0:
            self.n_rows += n
            return self._marked(first, _pair(times, filtered))
        all_times = np.concatenate([self._ordered_times(), times])
        tail = all_times[-latency:]
        self._times[:latency] = tail
        self._times[latency:] = tail
        self._time_pos = 0
        skip = max(0, latency - start_index)  # outputs for times before the stream's start
        if skip >= n:
            return self._empty()
        self.n_rows += n - skip
        return self._marked(first, _pair(all_times[skip:n], filtered[skip:]))

    def _ordered_times(self) -> np.ndarray:
        latency = self.latency_samples
        return self._times[self._time_pos:self._time_pos + latency]

    def _push_one(self, values: list[float], t: float, v: float | None) -> np.ndarray | None:
        """Lean path for one good sample: Python floats and small vectors.

        Returns None, consuming nothing, for a sample that is not plainly good (the
        chunk path checks, refuses or repairs it).
        """
        t_last = self._t_last
        bound = self.max_accel
        ok = all(-bound <= x <= bound for x in values) and abs(t) <= MAX_TIME
        if ok and t_last is not None:
            ok = self._dt_low <= t - t_last <= self._dt_high
        if ok and v is not None:
            ok = 0 <= v <= MAX_SPEED
        if not ok:
            return None
        self._clock_run = 0
        if self._pending is not None:
            self._switch(np.array(values))
        road = self._stage.step(values)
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
        if self._bridge is None:
            filtered = self._filter.step(road)
        else:
            filtered = self._bridge.step(road, values, self._filter)
        if not math.isfinite(filtered):
            raise FloatingPointError(_OVERFLOW)
        index = self.n_samples
        self.n_samples += 1
        latency = self.latency_samples
        if latency == 0:  # (the lift-off test needs the linear-phase mode's latency)
            self.n_rows += 1
            return np.array([[t, filtered]])
        pos = self._time_pos
        row_time = float(self._times[pos])  # the time of sample index - latency
        self._times[pos] = t
        self._times[pos + latency] = t
        pos += 1
        self._time_pos = 0 if pos == latency else pos
        if index < latency:
            return self._empty()
        row = self.n_rows
        self.n_rows += 1
        if self.airborne_column:
            return np.array([[row_time, filtered, self._bridge.mark(row)]])
        return np.array([[row_time, filtered]])

    # -- adaptive gains ------------------------------------------------------------------
    def _decide(self) -> None:
        """End of a feature window: let the policy choose the gains for the next one."""
        self._fill = 0
        policy = self.policy
        current = self._stage.gains
        features = window_features(policy.features, self._window_accel.T, self.fs,
                                   float(np.mean(self._window_speed)),
                                   policy.bounds.to_unit(current))
        gains = policy.gains(features)
        try:
            stage = build_stage(self.gain_file, gains)
        except (ValueError, np.linalg.LinAlgError):  # unstable: keep the gains that work
            self.rejected_switches += 1
            return
        self._pending = stage

    def _switch(self, first_values: np.ndarray) -> None:
        """Apply a pending gain change at the sample whose accelerations are given: the
        stage hands its state over (:meth:`~road_env.runtime.stages.Stage.hand_over`)."""
        self._stage.hand_over(self._pending, first_values)
        self._stage, self._pending = self._pending, None
        self.switches += 1

    # -- state ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The whole streaming state as plain JSON data (format ``road-env-runtime-state``).

        Fields: ``format``, ``version``, ``gain_file_sha256`` (which gain file it belongs
        to), the options ``on_bad``, ``rate_tolerance``, ``max_accel``, ``max_gap_s``,
        counters (``n_samples``, ``n_rows``, ``repaired``, ``repairs`` per kind,
        ``switches``, ``rejected_switches``), ``clock_run`` (samples in a row with a
        repaired time), ``closed``, ``t_last`` (or null), ``last_good``, ``last_speed``,
        ``road_last``, ``gains`` and ``pending_gains`` (or null), ``observer_state``
        (internal FOH state ``xi``), ``filter_history`` (FIR: the last ``2 * latency``
        recovered-road samples, oldest first; causal: the sections' state), ``times`` (the
        last ``latency`` input times), ``window_fill``, ``window_accel``,
        ``window_speed``, and ``airborne`` (null without the lift-off test; else the
        bridge's state: ``bridge``, ``column``, the open span's ``open_start``,
        ``last_air`` and ``left`` edge value, the closed spans rows still need
        ``spans_held``, and the counts). :meth:`from_state` checks every one
        (:mod:`road_env.runtime.state`).
        """
        return {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "gain_file_sha256": self.gain_file.fingerprint(),
            "on_bad": self.on_bad,
            "rate_tolerance": self.rate_tolerance,
            "max_accel": self.max_accel,
            "max_gap_s": self.max_gap_s,
            "n_samples": self.n_samples,
            "n_rows": self.n_rows,
            "repaired": self.repaired,
            "repairs": dict(self.repairs),
            "clock_run": self._clock_run,
            "switches": self.switches,
            "rejected_switches": self.rejected_switches,
            "closed": self.closed,
            "t_last": self._t_last,
            "last_good": [float(x) for x in self._last_good],
            "last_speed": float(self._last_speed),
            "road_last": self._road_last,
            "gains": self._stage.gains.tolist(),
            "pending_gains": None if self._pending is None else self._pending.gains.tolist(),
            "observer_state": self._stage.state().tolist(),
            "filter_history": self._filter.history().tolist(),
            "times": self._ordered_times().tolist(),
            "window_fill": self._fill,
            "window_accel": (self._window_accel.tolist() if self.policy is not None else []),
            "window_speed": (self._window_speed.tolist() if self.policy is not None else []),
            "airborne": (None if self._bridge is None else
                         {**self._bridge.state_dict(), "column": self.airborne_column}),
        }

    def save_state(self, path: str | os.PathLike) -> None:
        """Write :meth:`state_dict` as JSON, atomically."""
        atomic_write_text(path, json.dumps(self.state_dict()) + "\n")

    @classmethod
    def from_state(cls, gain_file: GainFile, state: dict | str | os.PathLike
                   ) -> StreamingRecoverer:
        """A recoverer that continues exactly where the saved one stopped.

        ``state`` is a :meth:`state_dict` or the path of a :meth:`save_state` file. It must
        belong to ``gain_file`` (same fingerprint). Every field is validated (type, finite,
        range, consistency with the gain file and the other fields); any problem is a
        ValueError ``"<path>: <field>: <problem>"``.
        """
        from road_env.runtime.state import load_state_file, validate_state

        where = "runtime state"
        if not isinstance(state, dict):
            where = str(state)
            state = load_state_file(state, gain_file)
        try:
            clean = validate_state(state, gain_file)
            return cls._restore(gain_file, clean)
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None

    @classmethod
    def _restore(cls, gain_file: GainFile, state: dict) -> StreamingRecoverer:
        """A recoverer from a state that :func:`~road_env.runtime.state.validate_state`
        cleaned (every field present, typed, in range)."""
        airborne = state["airborne"]
        self = cls(gain_file, on_bad=state["on_bad"], rate_tolerance=state["rate_tolerance"],
                   max_accel=state["max_accel"], max_gap_s=state["max_gap_s"],
                   bridge=True if airborne is None else airborne["bridge"],
                   airborne_column=airborne is not None and airborne["column"])
        if airborne is not None:
            self._bridge.load_state(airborne, state["n_samples"])
        for name in ("n_samples", "n_rows", "repaired", "switches", "rejected_switches"):
            setattr(self, name, state[name])
        self.repairs = dict(state["repairs"])
        self._clock_run = state["clock_run"]
        self._t_last = state["t_last"]
        self._last_good = list(state["last_good"])
        self._last_speed = state["last_speed"]
        self._road_last = state["road_last"]
        self._stage = stage_from_state(gain_file, state["gains"], state["observer_state"],
                                       self.n_samples > 0)
        if state["pending_gains"] is not None:
            self._pending = build_stage(gain_file, state["pending_gains"])
        self._filter.set_history(state["filter_history"])
        latency = self.latency_samples
        self._times[:latency] = state["times"]
        self._times[latency:] = state["times"]
        self._fill = state["window_fill"]
        if self.policy is not None:
            self._window_accel[:] = state["window_accel"]
            self._window_speed[:] = state["window_speed"]
        return self

    def state_shapes(self) -> dict[str, tuple[int, ...]]:
        """Shapes of the array fields of :meth:`state_dict` for this gain file."""
        history = self._filter.history().shape
        window = (self.window_samples,) if self.policy is not None else (0,)
        return {"last_good": (self.n_sensors,), "gains": self._stage.gains.shape,
                "observer_state": self._stage.state().shape, "filter_history": history,
                "times": (self.latency_samples,),
                "window_accel": window + ((self.n_sensors,) if self.policy is not None else ()),
                "window_speed": window}


def _pair(times: np.ndarray, road: np.ndarray) -> np.ndarray:
    rows = np.empty((times.size, 2))
    rows[:, 0] = times
    rows[:, 1] = road
    return rows


def _head(values: np.ndarray | None, count: int) -> np.ndarray | None:
    return None if values is None else values[:count]


def _tail(values: np.ndarray | None, start: int) -> np.ndarray | None:
    return None if values is None else values[start:]


_OVERFLOW = ("the recovery overflowed: a non-finite road value was refused rather than "
             "written (the input bounds should make this impossible; please report it)")


def _checked(rows: np.ndarray) -> np.ndarray:
    """``rows``, after one reduction proving them finite (the last line of defence)."""
    if rows.size and not math.isfinite(float(rows[:, 1].sum())):
        raise FloatingPointError(_OVERFLOW)
    return rows
