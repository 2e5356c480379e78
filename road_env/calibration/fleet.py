"""Blind calibration from a fleet's worth of drives: streamed spectra, bounded memory.

Hours of one car's drives do not fit in memory as whole records, and their speed varies
within a drive. :class:`SpectralAccumulator` is fed the two accelerations and the speed
chunk by chunk. It cuts each drive into fixed windows (:data:`WINDOW_S`, end-matched or
Hann), drops the windows it cannot use and adds the rest, per speed bin (log-spaced,
:data:`SPEED_BIN_WIDTH` wide), into four real spectra per frequency: ``|S|^2``, ``|U|^2``
and the real and imaginary parts of ``U S*`` (``S``, ``U`` the FFTs of ``zs''``,
``zu''``). The recovered road's periodogram is the quadratic form
``|(H + b) U + a S|^2`` in them, with ``H`` the runtime's double integrator's response
(exact first-order hold), so the wheel travel is never integrated in time. Its state is
bins x frequencies, whatever the hours; the same stream in any chunking gives the same
state, and two accumulators add (:meth:`SpectralAccumulator.merge`): drives can be
processed in parallel and combined.

Dropped windows, each counted:

* speed: the speed varies within the window by more than :data:`MAX_SPEED_SPREAD` of its
  mean (the road's features would smear over spatial frequency);
* airborne: the tyre leaves the road somewhere in the window
  (:func:`road_env.calibration.liftoff.airborne_mask`: the tyre force estimate reaches
  minus the static load, with the start car's ``mu/ms``), where the tyre-force identity
  fails;
* event: a road transient (a joint, a pothole) in the window, found as in
  :mod:`road_env.calibration.events` (the short-time energy of the recovered road's
  velocity, with the start car's ratios, over its median in the window).

:func:`fit_fleet` fits the ratios from the accumulated spectra: where the speed bins span
:data:`road_env.calibration.speeds.MIN_SPEED_RATIO`, the speed criterion
(:func:`road_env.calibration.speeds.fit_speed_spectra`, each speed bin's log spectrum free
in a quadratic of log spatial frequency, since different speed bins see different roads;
the log-mean's bias removed); from one speed, the power-law prior of
:mod:`road_env.calibration.blind` with its refusal
(:func:`road_env.calibration.reliability.blind_problems`). The stated sigma is the fit's
or, where larger, the delete-one jackknife's over :data:`REPLICAS` replicas of the drives
(a drive's replica set by its name), which holds the road-to-road scatter; plus, in
quadrature, how far the ratios move with one degree less of shape freedom (roads whose
kind goes with the speed, which every replica sees alike). A ratio stated beyond
:data:`MAX_SIGMA` is refused. :func:`calibrate_fleet` makes the gain file.

Measured (``benchmarks/bench_fleet_calibration.py``; ``docs/guide/calibration.md``): 0.3-0.6 s
per hour of 500 Hz data in memory on one core, 2.7 s per hour from CSV (1.9 x parsing
alone); 35 of 36 ratios within 2 sigma on 18 fleets of 1 h.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import scipy.ndimage
import scipy.special

from road_env.calibration.blind import (
    BINS_PER_DECADE,
    FIT_BAND_HZ,
    NOISE_SHARE,
    SpectralFit,
    _fit_parts,
    _prior_shift,
    prior_band,
)
from road_env.calibration.calibrate import Calibration, UnreliableCalibration, _physical_b
from road_env.calibration.drives import MIN_BLIND_DURATION_S, CalibrationError
from road_env.calibration.events import EVENT_BAND_HZ, EVENT_THRESHOLD, EVENT_WINDOW_S
from road_env.calibration.liftoff import airborne_mask
from road_env.calibration.reliability import MAX_BLIND_SIGMA, blind_problems, unidentified
from road_env.calibration.spectra import LogBins
from road_env.calibration.speeds import MIN_SPEED_RATIO, SpeedFit, fit_speed_spectra
from road_env.gainfile import GainFile, Provenance
from road_env.tyre_force import DEFAULT_LEAK, TyreForceRecovery
from road_env.vehicle import QuarterCar

__all__ = ["MAX_SPEED_SPREAD", "REPLICAS", "SPEED_BIN_WIDTH", "WINDOW_S", "FleetFit",
           "SpectralAccumulator", "SpeedGroup", "SuspensionEstimate", "calibrate_fleet",
           "fit_fleet", "integrator_response"]

#: Window length, s: 16 s resolves 0.0625 Hz, fine enough at the 0.6 Hz low edge.
WINDOW_S = 16.0
#: Largest (max - min) / mean of the speed within a window that is kept.
MAX_SPEED_SPREAD = 0.05
#: Relative width of a speed bin (log-spaced).
SPEED_BIN_WIDTH = 0.05
#: Replicas of the state (each a share of the drives), left out one at a time by the
#: jackknife of the stated sigma.
REPLICAS = 8
#: Seconds of a drive that go to one replica: a drive's replica is set by its name, and
#: a long drive moves to the next replica every so often. So the replicas see different
#: roads, and their scatter holds the road-to-road variation, not only the periodogram's.
REPLICA_SEGMENT_S = 300.0
#: Accelerometer noise band, share of the sample rate (as ``accelerometer_noise_std``).
NOISE_BAND = (0.35, 0.475)
#: Degree of the polynomial in log spatial frequency each speed bin's log spectrum is
#: free in (its roads' level, waviness and bend), in the speed criterion.
FREE_SHAPE = 2
#: Scale of a robust loss (soft L1) for the speed criterion's weighted residuals, or None
#: for least squares (measured on 18 fleets of 1 h: soft L1 at 2 left the ratios 2.7 % and
#: 3.2 % RMS off, least squares 2.2 % and 3.0 %).
ROBUST: float | None = None
#: Largest stated relative one-sigma of a ratio that is written without --force.
MAX_SIGMA = MAX_BLIND_SIGMA  # the blind and reference calibrations' limit (25 %)
#: Fewest windows a speed bin needs to enter a fit.
MIN_WINDOWS = 2
#: Suspension band, Hz (as the whole-record suspension fit).
SUSPENSION_BAND_HZ = (0.6, 15.0)
_WINDOWS = ("end-matched", "hann")
_REASONS = ("speed", "airborne", "event")


def integrator_response(frequencies: np.ndarray, fs: float) -> np.ndarray:
    """The runtime's double integrator (exact first-order hold, no leak) at
    ``frequencies`` Hz: ``zu`` over ``zu''``, about ``-1/w^2 + dt^2/12``."""
    system = TyreForceRecovery((1.0, 1.0), leak=0.0).integrator(fs).discrete
    z = np.exp(2j * np.pi * np.asarray(frequencies, dtype=float) / fs)
    eye = np.eye(system.n_states)
    out = np.array([(system.C @ np.linalg.solve(zk * eye - system.A, system.B))[0]
                    for zk in z], dtype=complex)
    return out + system.D[0]


@dataclass
class _SpeedBin:
    """The sums of one speed bin, one row per replica."""

    spectra: np.ndarray  # (REPLICAS, 4, n_freq)
    windows: np.ndarray  # (REPLICAS,)
    speed_sum: np.ndarray  # (REPLICAS,)


class SpectralAccumulator:
    """Welch-style spectra of a car's drives per speed bin, fed chunk by chunk.

    Parameters
    ----------
    fs : float
        Sample rate, Hz (every drive fed to it).
    start : (float, float)
        The start car's ``(ms/kt, mu/kt)``, s^2: the event detector's recovered road.
    mu_per_ms : float
        The start car's ``mu/ms``: the lift-off detector.
    noise_std : float, optional
        Accelerometer noise, m/s^2 (the lift-off threshold; the fit estimates it from the
        sprung channel's high-frequency floor unless given).
    window_s : float
        Window length, s.
    window : {"end-matched", "hann"}
        End-matched rectangular windows, not overlapping (the periodogram's ordinates
        independent, as the whole-record fits assume), or Hann windows overlapping by half.
    max_speed_spread, speed_bin_width : float
        See :data:`MAX_SPEED_SPREAD`, :data:`SPEED_BIN_WIDTH`.
    drop_events : bool
        Drop windows with a road event (they are counted either way).
    """

    def __init__(self, fs: float, start: tuple[float, float], mu_per_ms: float, *,
                 noise_std: float | None = None, window_s: float = WINDOW_S,
                 window: str = "hann", max_speed_spread: float = MAX_SPEED_SPREAD,
                 speed_bin_width: float = SPEED_BIN_WIDTH, drop_events: bool = True) -> None:
        fs = float(fs)
        if not (math.isfinite(fs) and fs > 0):
            raise ValueError(f"sample rate must be positive and finite, got {fs!r}")
        if window not in _WINDOWS:
            raise ValueError(f"window must be one of {_WINDOWS}, got {window!r}")
        a0, b0 = (float(v) for v in start)
        for name, value in (("ms/kt", a0), ("mu/kt", b0), ("mu/ms", float(mu_per_ms)),
                            ("window_s", float(window_s)), ("speed_bin_width",
                                                            float(speed_bin_width))):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        self.fs = fs
        self.start = (a0, b0)
        self.mu_per_ms = float(mu_per_ms)
        self.noise_std = None if noise_std is None else float(noise_std)
        self.window = window
        self.length = round(float(window_s) * fs)
        if self.length < 64:
            raise ValueError(f"a window of {window_s:g} s at {fs:g} Hz holds "
                             f"{self.length} samples, too few")
        self.hop = self.length if window == "end-matched" else self.length // 2
        self.max_speed_spread = float(max_speed_spread)
        self.speed_bin_width = float(speed_bin_width)
        self.drop_events = bool(drop_events)
        freqs = np.fft.rfftfreq(self.length, 1.0 / fs)
        top = min(FIT_BAND_HZ[1], 0.4 * fs)
        self._band = (freqs >= FIT_BAND_HZ[0]) & (freqs <= top)
        self.frequencies = freqs[self._band]
        self._noise_band = (freqs > NOISE_BAND[0] * fs) & (freqs < NOISE_BAND[1] * fs)
        self._taper = (np.ones(self.length) if window == "end-matched" else
                       np.hanning(self.length + 1)[:-1])
        self.taper_energy = float(np.sum(self._taper ** 2))
        self._ramp = np.linspace(0.0, 1.0, self.length)
        # The event detector: the recovered road's velocity band-passed, from the
        # end-matched window (continuous at its wrap).
        h = integrator_response(freqs[1:], fs)
        w = 2.0 * np.pi * freqs
        inside = (freqs >= EVENT_BAND_HZ[0]) & (freqs <= min(EVENT_BAND_HZ[1], 0.4 * fs))
        hu = np.zeros(freqs.size, dtype=complex)
        hu[1:] = h + b0
        self._detect_u = np.where(inside, 1j * w * hu, 0.0)
        self._detect_s = np.where(inside, 1j * w * a0, 0.0)
        self._energy_window = max(1, round(EVENT_WINDOW_S * fs))
        # State.
        self.bins: dict[int, _SpeedBin] = {}
        self.noise_sum = np.zeros(int(self._noise_band.sum()))
        self.noise_windows = 0
        self.counts = {"windows": 0, "kept": 0, **{reason: 0 for reason in _REASONS},
                       "samples": 0, "airborne_samples": 0, "checked_samples": 0, "drives": 0}
        self._buffer = np.zeros((2, 0))
        self._speed = np.zeros(0)
        self._index = 0  # window of the current drive
        self._replica0 = 0  # the current drive's first replica (from its name)
        self._segment = max(1, round(REPLICA_SEGMENT_S * fs / self.hop))

    # -- feeding -------------------------------------------------------------------------
    def push(self, accelerations: np.ndarray, speed: float | np.ndarray,
             name: str = "drive") -> None:
        """Add samples of the current drive.

        Parameters
        ----------
        accelerations : numpy.ndarray
            ``(2, n)``: sprung then unsprung acceleration, m/s^2, at :attr:`fs`.
        speed : float or numpy.ndarray
            m/s: one value for the chunk, or ``(n,)``, one per sample.
        name : str
            The drive's name, for messages; its first chunk's also sets the drive's
            replica (so that any chunking and any order of drives give the same state).

        Raises
        ------
        ValueError
            Wrong shape, a value that is not finite, a speed that is not positive.
        """
        accel = np.asarray(accelerations, dtype=float)
        if accel.ndim != 2 or accel.shape[0] != 2:
            raise ValueError(f"{name}: accelerations must have shape (2, n_samples) "
                             f"(sprung_accel, unsprung_accel), got {accel.shape}")
        n = accel.shape[1]
        speed = np.asarray(speed, dtype=float)
        if speed.ndim == 0:
            speed = np.full(n, float(speed))
        if speed.shape != (n,):
            raise ValueError(f"{name}: speed must be one value or one per sample ({n}), got "
                             f"shape {speed.shape}")
        bad = np.flatnonzero(~np.isfinite(accel).all(axis=0))
        if bad.size:
            raise ValueError(f"{name}: sample {int(bad[0])}: an acceleration is not finite "
                             f"({accel[:, bad[0]].tolist()})")
        bad = np.flatnonzero(~(np.isfinite(speed) & (speed > 0)))
        if bad.size:
            raise ValueError(f"{name}: sample {int(bad[0])}: speed {float(speed[bad[0]])!r} "
                             "m/s: it must be positive and finite (the car moving)")
        if self._index == 0 and self._buffer.shape[1] == 0:
            self._replica0 = zlib.crc32(name.encode("utf-8", "surrogateescape")) % REPLICAS
        self.counts["samples"] += n
        self._buffer = np.concatenate([self._buffer, accel], axis=1)
        self._speed = np.concatenate([self._speed, speed])
        start = 0
        while self._buffer.shape[1] - start >= self.length:
            self._window(self._buffer[:, start:start + self.length],
                         self._speed[start:start + self.length])
            start += self.hop
        if start:
            self._buffer = self._buffer[:, start:].copy()
            self._speed = self._speed[start:].copy()

    def end_drive(self) -> None:
        """End the current drive: its last partial window is left out, and the next
        samples start a new drive (no window spans two drives)."""
        if self._index or self._buffer.shape[1]:
            self.counts["drives"] += 1
        self._buffer = np.zeros((2, 0))
        self._speed = np.zeros(0)
        self._index = 0

    def _window(self, accel: np.ndarray, speed: np.ndarray) -> None:
        index = self._index
        self._index += 1
        self.counts["windows"] += 1
        mean = float(np.mean(speed))
        if (float(np.max(speed)) - float(np.min(speed))) > self.max_speed_spread * mean:
            self.counts["speed"] += 1
            return
        airborne = airborne_mask(accel, self.mu_per_ms, noise_std=self.noise_std or 0.0)
        self.counts["checked_samples"] += accel.shape[1]
        flown = int(np.count_nonzero(airborne))
        self.counts["airborne_samples"] += flown
        if flown:
            self.counts["airborne"] += 1
            return
        matched = accel - accel[:, :1] - (accel[:, -1:] - accel[:, :1]) * self._ramp
        spectra = np.fft.rfft(matched, axis=-1)
        if self._is_event(spectra):
            self.counts["event"] += 1
            if self.drop_events:
                return
        if self.window == "hann":
            centred = accel - accel.mean(axis=1, keepdims=True)
            spectra = np.fft.rfft(centred * self._taper, axis=-1)
        s, u = spectra[0], spectra[1]
        self.noise_sum += s[self._noise_band].real ** 2 + s[self._noise_band].imag ** 2
        self.noise_windows += 1
        s, u = s[self._band], u[self._band]
        cross = u * np.conj(s)
        values = np.stack([s.real ** 2 + s.imag ** 2, u.real ** 2 + u.imag ** 2, cross.real,
                           cross.imag])
        key = math.floor(math.log(mean) / math.log1p(self.speed_bin_width))
        entry = self.bins.get(key)
        if entry is None:
            entry = self.bins[key] = _SpeedBin(np.zeros((REPLICAS, 4, self.frequencies.size)),
                                               np.zeros(REPLICAS), np.zeros(REPLICAS))
        replica = (self._replica0 + index // self._segment) % REPLICAS
        entry.spectra[replica] += values
        entry.windows[replica] += 1
        entry.speed_sum[replica] += mean
        self.counts["kept"] += 1

    def _is_event(self, spectra: np.ndarray) -> bool:
        velocity = np.fft.irfft(self._detect_s * spectra[0] + self._detect_u * spectra[1],
                                self.length)
        energy = scipy.ndimage.uniform_filter1d(velocity * velocity, self._energy_window,
                                                mode="wrap")
        level = float(np.median(energy))
        return bool(np.max(energy) > EVENT_THRESHOLD * max(level, np.finfo(float).tiny))

    # -- combining -----------------------------------------------------------------------
    def _compatible(self, other: SpectralAccumulator) -> None:
        same = (self.fs == other.fs and self.length == other.length
                and self.window == other.window and self.start == other.start
                and self.mu_per_ms == other.mu_per_ms
                and self.speed_bin_width == other.speed_bin_width
                and self.max_speed_spread == other.max_speed_spread
                and self.drop_events == other.drop_events)
        if not same:
            raise ValueError(f"cannot merge accumulators of different settings ({self.fs:g} "
                             f"and {other.fs:g} Hz, windows {self.length} and {other.length} "
                             f"samples {self.window}/{other.window}, start {self.start} and "
                             f"{other.start})")

    def merge(self, other: SpectralAccumulator) -> SpectralAccumulator:
        """Add ``other``'s sums to this one's (in place; returns ``self``): the state of
        both streams, as if their drives had been fed to one accumulator. Partial windows
        of unfinished drives are not carried over."""
        self._compatible(other)
        for key, entry in other.bins.items():
            mine = self.bins.get(key)
            if mine is None:
                self.bins[key] = _SpeedBin(entry.spectra.copy(), entry.windows.copy(),
                                           entry.speed_sum.copy())
            else:
                mine.spectra += entry.spectra
                mine.windows += entry.windows
                mine.speed_sum += entry.speed_sum
        self.noise_sum += other.noise_sum
        self.noise_windows += other.noise_windows
        for key, value in other.counts.items():
            self.counts[key] += value
        return self

    @property
    def state_nbytes(self) -> int:
        """Bytes of the accumulated state (the sums; the pending samples of the current
        drive, under one window, not counted)."""
        per_bin = sum(a.nbytes for entry in self.bins.values()
                      for a in (entry.spectra, entry.windows, entry.speed_sum))
        return per_bin + self.noise_sum.nbytes

    def state(self) -> dict[str, np.ndarray]:
        """The sums as arrays (for comparisons and saving): speed-bin keys, spectra
        ``(n_bins, REPLICAS, 4, n_freq)``, windows and speed sums ``(n_bins, REPLICAS)``,
        the noise band's sum."""
        keys = sorted(self.bins)
        return {"keys": np.array(keys, dtype=int),
                "spectra": np.array([self.bins[k].spectra for k in keys]).reshape(
                    len(keys), REPLICAS, 4, self.frequencies.size),
                "windows": np.array([self.bins[k].windows for k in keys]).reshape(
                    len(keys), REPLICAS),
                "speed_sum": np.array([self.bins[k].speed_sum for k in keys]).reshape(
                    len(keys), REPLICAS),
                "noise_sum": self.noise_sum.copy()}

    # -- what it holds -------------------------------------------------------------------
    @property
    def hours(self) -> float:
        return self.counts["samples"] / self.fs / 3600.0

    def estimated_noise_std(self) -> float:
        """The sprung channel's white-noise floor, m/s^2 per sample (median over
        :data:`NOISE_BAND` of the kept windows' mean periodogram)."""
        if self.noise_windows == 0:
            raise CalibrationError("no usable window: nothing to estimate the noise from")
        mean = self.noise_sum / self.noise_windows
        return float(math.sqrt(np.median(mean) / self.taper_energy))

    def shares(self) -> dict[str, float]:
        """Share of the windows dropped for each reason (and kept), and of the checked
        samples airborne."""
        windows = max(self.counts["windows"], 1)
        out = {reason: self.counts[reason] / windows for reason in (*_REASONS, "kept")}
        out["airborne_samples"] = (self.counts["airborne_samples"]
                                   / max(self.counts["checked_samples"], 1))
        return out

    def groups(self, replica: int | None = None, noise_std: float | None = None, *,
               exclude: int | None = None) -> list[SpeedGroup]:
        """The speed bins with at least :data:`MIN_WINDOWS` windows, as
        :class:`SpeedGroup`: of one replica, of all but ``exclude``, or of all."""
        noise = self.estimated_noise_std() if noise_std is None else float(noise_std)
        h = integrator_response(self.frequencies, self.fs)
        out = []
        for key in sorted(self.bins):
            entry = self.bins[key]
            rows = np.ones(REPLICAS, dtype=bool)
            if replica is not None:
                rows = np.arange(REPLICAS) == replica
            if exclude is not None:
                rows &= np.arange(REPLICAS) != exclude
            windows = float(entry.windows[rows].sum())
            if windows < MIN_WINDOWS:
                continue
            speed = float(entry.speed_sum[rows].sum()) / windows
            out.append(SpeedGroup(speed=speed, frequencies=self.frequencies, fs=self.fs,
                                  spectra=entry.spectra[rows].sum(axis=0) / windows,
                                  averages=windows, response=h, noise_std=noise,
                                  taper_energy=self.taper_energy,
                                  name=f"{speed:.3g} m/s ({windows:.0f} windows)"))
        return out


@dataclass
class SpeedGroup:
    """One speed bin's mean spectra: the recovered road's periodogram as a quadratic form
    in ``(a, b)`` (what :func:`road_env.calibration.speeds.fit_speed_spectra` and the
    power-law fit need).

    Attributes
    ----------
    speed : float
        Mean speed of its windows, m/s.
    frequencies : numpy.ndarray
        Hz.
    spectra : numpy.ndarray
        ``(4, n_freq)`` mean per window of ``|S|^2``, ``|U|^2``, ``Re(U S*)``,
        ``Im(U S*)``.
    averages : float
        Windows averaged.
    response : numpy.ndarray
        The double integrator's response at ``frequencies``.
    fs, noise_std, taper_energy : float
        Sample rate (Hz), accelerometer noise (m/s^2) and the window's ``sum w^2``.
    name : str
        For messages.
    """

    speed: float
    frequencies: np.ndarray
    fs: float
    spectra: np.ndarray
    averages: float
    response: np.ndarray
    noise_std: float
    taper_energy: float
    name: str = "speed bin"
    band: tuple[float, float] = field(init=False)
    scale: float = field(init=False)

    def __post_init__(self) -> None:
        self.band = prior_band(self.speed, self.fs)
        self.scale = self.fs * self.taper_energy / 2.0  # |X|^2 to a one-sided PSD

    def power(self, a: float, b: float) -> np.ndarray:
        """Mean ``|(H + b) U + a S|^2`` per window."""
        ss, uu, re, im = self.spectra
        h = self.response + b
        return (h.real ** 2 + h.imag ** 2) * uu + a * a * ss + 2.0 * a * (
            h.real * re - h.imag * im)

    def noise(self, a: float, b: float) -> np.ndarray:
        """The accelerometer noise's expected share of :meth:`power` (white, the same on
        both channels)."""
        h = self.response + b
        return self.taper_energy * self.noise_std ** 2 * (h.real ** 2 + h.imag ** 2 + a * a)


class _BinsView:
    """:class:`LogBins` whose ``counts`` are the independent periodogram values per bin
    (:func:`hann_effective`), for the power-law fit's weights and expected scatter."""

    def __init__(self, bins: LogBins, averages: float) -> None:
        self._bins = bins
        self.centres = bins.centres
        self.counts = np.maximum(hann_effective(bins.counts, averages), 1.0)

    def mean(self, values: np.ndarray) -> np.ndarray:
        return self._bins.mean(values)


class _PowerLawPart:
    """A speed group as the power-law fit of :mod:`road_env.calibration.blind` sees a
    drive (its ``_DriveSpectrum``'s interface)."""

    def __init__(self, group: SpeedGroup) -> None:
        self.group = group
        self.band = group.band
        if self.band[1] / self.band[0] < 10:
            raise CalibrationError(
                f"{group.name}: at {group.speed:g} m/s and {group.fs:g} Hz the road prior "
                f"holds only in {self.band[0]:.3g}-{self.band[1]:.3g} Hz, less than a decade")
        inside = (group.frequencies >= self.band[0]) & (group.frequencies <= self.band[1])
        self._inside = inside
        real = LogBins.over(group.frequencies[inside], self.band, BINS_PER_DECADE)
        self.bins = _BinsView(real, group.averages)
        k = self.bins.counts
        self._unbias = np.exp(np.log(k) - scipy.special.digamma(k))
        self.noise_std = group.noise_std
        self.event_share = 0.0

    def power(self, a: float, b: float) -> np.ndarray:
        return self.group.power(a, b)[self._inside]

    def noise(self, a: float, b: float) -> np.ndarray:
        return self.group.noise(a, b)[self._inside]

    def binned(self, a: float, b: float) -> np.ndarray:
        """Bin means, freed of the log-mean's bias (the fit takes their log)."""
        power = self.power(a, b)
        clean = np.maximum(power - self.noise(a, b), 1e-3 * power)
        return self.bins.mean(clean) / self.group.scale * self._unbias

    def usable(self, a: float, b: float) -> np.ndarray:
        return self.bins.mean(self.noise(a, b)) < NOISE_SHARE * self.bins.mean(self.power(a, b))


@dataclass(frozen=True)
class SuspensionEstimate:
    """``ks/ms`` (s^-2), ``cs/ms`` (s^-1) from the accumulated spectra, with one-sigma,
    and the share of the body acceleration's power they explain."""

    ks_per_ms: float
    cs_per_ms: float
    ks_per_ms_std: float
    cs_per_ms_std: float
    explained: float


def _suspension(groups: list[SpeedGroup]) -> SuspensionEstimate:
    """The body's equation ``S = (k + j w c) D``, ``D = (U - S) / (j w)^2``, by least
    squares over every window and frequency of the band: ``k`` and ``c`` decouple."""
    num_k = num_c = den_k = den_c = total = n = 0.0
    for g in groups:
        f = g.frequencies
        keep = (f >= SUSPENSION_BAND_HZ[0]) & (f <= min(SUSPENSION_BAND_HZ[1], 0.4 * g.fs))
        w = 2.0 * np.pi * f[keep]
        ss, uu, re, im = (x[keep] * g.averages for x in g.spectra)
        # E = U - S; sum S E* = (Re - ss) - j Im (conj of U S*), |E|^2 = uu + ss - 2 Re;
        # D = -E / w^2.
        dd = (uu + ss - 2.0 * re) / w ** 4
        x_re, x_im = -(re - ss) / w ** 2, im / w ** 2  # sum S D*
        num_k += float(np.sum(x_re))
        den_k += float(np.sum(dd))
        num_c += float(np.sum(w * x_im))
        den_c += float(np.sum(w * w * dd))
        total += float(np.sum(ss))
        n += float(keep.sum()) * g.averages
    if den_k <= 0 or den_c <= 0:
        raise CalibrationError("no spectrum in the suspension band")
    k, c = num_k / den_k, num_c / den_c
    residual = total - k * num_k - c * num_c
    s2 = max(residual, 0.0) / max(2.0 * n - 2.0, 1.0)
    if not (k > 0 and c > 0):
        raise CalibrationError(f"the suspension fit gave ks/ms = {k:.4g}, cs/ms = {c:.4g}: "
                               "not a spring and damper (are the channels swapped?)")
    return SuspensionEstimate(k, c, math.sqrt(s2 / den_k), math.sqrt(s2 / den_c),
                              1.0 - residual / total)


@dataclass(frozen=True)
class FleetFit:
    """Result of :func:`fit_fleet`.

    Attributes
    ----------
    a, b, a_std, b_std : float
        ``ms/kt``, ``mu/kt`` (s^2, as the recovery runs them) and their one-sigma: the
        larger of the fit's and the jackknife's over the replicas, with ``shape_shift``
        added in quadrature.
    method : {"speed criterion", "power law"}
        Which criterion gave them.
    speeds : tuple of float
        Mean speed of each speed bin fitted, m/s.
    windows : tuple of float
        Windows per speed bin.
    residual_db : float
        The fit's residual RMS, dB.
    noise_std : float
        Accelerometer noise used, m/s^2.
    fit_std : (float, float)
        The fit's own one-sigma of ``(a, b)`` (the curvature's, scaled by the residual).
    jackknife_std : (float, float) or None
        The delete-one-replica jackknife's one-sigma (each of :data:`REPLICAS` replicas is
        a share of the drives, by name): the road-to-road scatter included; None with
        fewer than three replicas or where one cannot be left out.
    shape_shift : (float, float) or None
        How far ``(a, b)`` move when each speed bin's shape freedom is one degree less
        (the speed criterion only): added to the sigma in quadrature.
    problems : tuple of str
        Why the data cannot support the result (the power-law prior's refusals, too
        little excitation near the modes); empty when they can.
    suspension : SuspensionEstimate or None
        ``ks/ms``, ``cs/ms`` from the same spectra.
    shares : dict
        :meth:`SpectralAccumulator.shares`.
    spectrum : SpectralFit or None
        The power-law fit, where it was used.
    speed_fit : SpeedFit or None
        The speed criterion's fit, where it was used.
    """

    a: float
    b: float
    a_std: float
    b_std: float
    method: str
    speeds: tuple[float, ...]
    windows: tuple[float, ...]
    residual_db: float
    noise_std: float
    fit_std: tuple[float, float]
    jackknife_std: tuple[float, float] | None
    shape_shift: tuple[float, float] | None
    problems: tuple[str, ...]
    suspension: SuspensionEstimate | None
    shares: dict
    spectrum: SpectralFit | None = None
    speed_fit: SpeedFit | None = None

    def describe(self) -> str:
        """One line for a summary or a provenance."""
        shares = self.shares
        speeds = (f"{min(self.speeds):.3g}-{max(self.speeds):.3g}" if len(self.speeds) > 1
                  else f"{self.speeds[0]:.3g}")
        return (f"{self.method} over {len(self.speeds)} speed bin(s) at {speeds} m/s, "
                f"{sum(self.windows):.0f} windows kept ({100 * shares['kept']:.1f} %; "
                f"dropped: speed varying {100 * shares['speed']:.1f} %, airborne "
                f"{100 * shares['airborne']:.1f} %, road events {100 * shares['event']:.1f} %"
                f"); {100 * shares['airborne_samples']:.2f} % of the samples airborne; "
                f"residual {self.residual_db:.2f} dB; noise {self.noise_std:.3g} m/s^2"
                f"; sigma of ms/kt, mu/kt: {self._sigma_parts()}")

    def _sigma_parts(self) -> str:
        def rel(pair: tuple[float, float] | None) -> str:
            if pair is None:
                return "-"
            return f"{100 * pair[0] / self.a:.2g} %, {100 * pair[1] / self.b:.2g} %"
        return (f"fit {rel(self.fit_std)}, jackknife {rel(self.jackknife_std)}, shape "
                f"{rel(self.shape_shift)}, stated {rel((self.a_std, self.b_std))}")


def hann_effective(ordinates: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """Independent periodogram values in the mean of ``ordinates`` neighbouring
    frequencies of ``windows`` Hann windows overlapping by half: neighbouring ordinates'
    powers correlate by 0.44 and the next by 0.03 (a variance ``1.94 / m`` for ``m``
    large), overlapping windows' by 0.03 (a factor 1.06)."""
    m = np.asarray(ordinates, dtype=float)
    per_window = np.where(m > 0, m / (1.0 + 0.94 * (1.0 - 1.0 / np.maximum(m, 1.0))), 0.0)
    return per_window * np.asarray(windows, dtype=float) / 1.06


def _diverse(groups: list[SpeedGroup]) -> bool:
    speeds = [g.speed for g in groups]
    return len(speeds) >= 2 and max(speeds) >= MIN_SPEED_RATIO * min(speeds)


def _fit_groups(groups: list[SpeedGroup], start: tuple[float, float]
                ) -> tuple[str, float, float, float, float, float, object]:
    if _diverse(groups):
        fit = fit_speed_spectra(groups, start, free_shape=FREE_SHAPE,
                                effective=hann_effective, robust=ROBUST)
        return "speed criterion", fit.a, fit.b, fit.a_std, fit.b_std, fit.residual_db, fit
    parts = [_PowerLawPart(g) for g in groups]
    names = tuple(SimpleNamespace(name=g.name) for g in groups)
    fit = _fit_parts(parts, names, *start)
    try:  # the prior shift, as for whole drives (blind_problems refuses a bent road by it)
        bent = _fit_parts(parts, names, *start, bend=True)
    except (ValueError, np.linalg.LinAlgError):
        bent = None
    if bent is not None:
        fit = replace(fit, bent=bent, prior_shift=_prior_shift(fit, bent))
    return "power law", fit.a, fit.b, fit.a_std, fit.b_std, fit.residual_db, fit


def fit_fleet(accumulator: SpectralAccumulator, start: tuple[float, float], *,
              noise_std: float | None = None,
              modes_hz: tuple[float, float] | None = None) -> FleetFit:
    """Blind ``ms/kt`` and ``mu/kt`` from an accumulator's spectra.

    Parameters
    ----------
    accumulator : SpectralAccumulator
        The car's drives, streamed.
    start : (float, float)
        Starting ``(a, b)``, s^2.
    noise_std : float, optional
        Accelerometer noise, m/s^2; estimated from the spectra by default.
    modes_hz : (float, float), optional
        Body-mode and wheel-hop frequencies, Hz, for the power-law path's excitation check
        (the start car's by default none).

    Raises
    ------
    CalibrationError
        No usable window, too little driving (under
        :data:`road_env.calibration.drives.MIN_BLIND_DURATION_S` kept), or a fit that
        cannot be made.
    """
    noise = accumulator.estimated_noise_std() if noise_std is None else float(noise_std)
    groups = accumulator.groups(noise_std=noise)
    kept = sum(g.averages for g in groups) * accumulator.length / accumulator.fs
    if not groups or kept < MIN_BLIND_DURATION_S:
        shares = accumulator.shares()
        raise CalibrationError(
            f"too little usable driving: {kept:.3g} s in speed bins of at least "
            f"{MIN_WINDOWS} windows, of {accumulator.counts['samples'] / accumulator.fs:.4g} s "
            f"fed ({100 * shares['speed']:.0f} % of the windows dropped for a varying speed, "
            f"{100 * shares['airborne']:.0f} % airborne, {100 * shares['event']:.0f} % road "
            f"events); at least {MIN_BLIND_DURATION_S:g} s are needed")
    a0, b0 = (float(v) for v in start)
    method, a, b, a_std, b_std, residual_db, fit = _fit_groups(groups, (a0, b0))
    # The curvature's sigma trusts the bins to be independent and the roads of every speed
    # bin to be alike in shape. Drives are not: the jackknife over the replicas (each a
    # share of the drives, by name) holds the road-to-road scatter too; the stated sigma
    # is the larger of the two.
    fit_std = (a_std, b_std)
    leave_out = []
    for replica in range(REPLICAS):
        if not any(entry.windows[replica] for entry in accumulator.bins.values()):
            continue
        sub = accumulator.groups(exclude=replica, noise_std=noise)
        if not sub or (method == "speed criterion") != _diverse(sub):
            leave_out = []
            break
        try:
            _, ra, rb, *_ = _fit_groups(sub, (a0, b0))
        except (CalibrationError, ValueError, np.linalg.LinAlgError):
            leave_out = []
            break
        leave_out.append((ra, rb))
    jackknife = None
    if len(leave_out) >= 3:
        k = len(leave_out)
        values = np.array(leave_out)
        spread = np.sqrt((k - 1) / k * np.sum((values - values.mean(axis=0)) ** 2, axis=0))
        jackknife = (float(spread[0]), float(spread[1]))
        a_std, b_std = max(a_std, jackknife[0]), max(b_std, jackknife[1])
    # Roads whose kind goes with the speed (concrete on highways, joints in town) differ in
    # shape from speed bin to speed bin beyond what each bin's freedom takes up, in every
    # replica alike: the jackknife cannot see that. How far the ratios move when the
    # freedom is one degree less is added for it, in quadrature.
    shape_shift = None
    if method == "speed criterion":
        try:
            stiffer = fit_speed_spectra(groups, (a0, b0), free_shape=FREE_SHAPE - 1,
                                        effective=hann_effective, robust=ROBUST)
        except (ValueError, np.linalg.LinAlgError):
            stiffer = None
        if stiffer is not None:
            shape_shift = (abs(stiffer.a - a), abs(stiffer.b - b))
            a_std, b_std = math.hypot(a_std, shape_shift[0]), math.hypot(b_std, shape_shift[1])
    problems: list[str] = []
    spectrum = speed_fit = None
    if method == "power law":
        spectrum = fit
        problems = blind_problems(fit, [g.speed for g in groups], modes_hz)
    else:
        speed_fit = fit
    weak = [f"{name} (+-{100 * std:.0f} %)" for name, std
            in unidentified((("ms/kt", a, a_std), ("mu/kt", b, b_std)), MAX_SIGMA)]
    if weak:
        problems.append(f"the drives do not fix {' and '.join(weak)}: beyond the "
                        f"+-{100 * MAX_SIGMA:g} % a calibration may state; what would help: "
                        "more hours of driving, at more speeds")
    try:
        suspension = _suspension(groups)
    except CalibrationError:
        suspension = None
    return FleetFit(a=a, b=b, a_std=a_std, b_std=b_std, method=method,
                    speeds=tuple(g.speed for g in groups),
                    windows=tuple(g.averages for g in groups), residual_db=residual_db,
                    noise_std=noise, fit_std=fit_std, jackknife_std=jackknife,
                    shape_shift=shape_shift,
                    problems=tuple(problems),
                    suspension=suspension, shares=accumulator.shares(), spectrum=spectrum,
                    speed_fit=speed_fit)


def calibrate_fleet(start: GainFile, accumulator: SpectralAccumulator, *,
                    method: str | None = None, noise_std: float | None = None,
                    force: bool = False) -> Calibration:
    """The calibrated gain file from an accumulator of the car's drives
    (:func:`fit_fleet`), as :func:`road_env.calibration.calibrate` makes it from whole
    drives: the start file's ``ms`` kept, ``kt`` and ``mu`` from the tyre ratios, ``ks``
    and ``cs`` from the suspension estimate; an observer keeps the start file's gains.

    Raises
    ------
    CalibrationError
        The data cannot support a calibration; :class:`UnreliableCalibration` when the fit
        was made but the data do not support it (unless ``force``, which marks it).
    """
    method = start.method if method is None else method
    if method not in ("tyre-force", "observer"):
        raise ValueError(f"method must be 'tyre-force' or 'observer', got {method!r}")
    if not math.isclose(accumulator.fs, start.sample_rate_hz, rel_tol=1e-6):
        raise CalibrationError(f"the drives are sampled at {accumulator.fs:g} Hz, the start "
                               f"gain file runs at {start.sample_rate_hz:g} Hz")
    car0 = start.car
    start_ratios = (car0.ms / car0.kt, car0.mu / car0.kt)
    fit = fit_fleet(accumulator, start_ratios, noise_std=noise_std,
                    modes_hz=car0.undamped_natural_frequencies())
    fs = start.sample_rate_hz
    a, b = fit.a, fit.b
    parameters = {"ms/kt": (a, fit.a_std), "mu/kt": (b, fit.b_std)}
    suspension = fit.suspension
    ks, cs = car0.ks, car0.cs
    extra: dict = {"fleet": fit.describe()}
    if suspension is not None:
        ks, cs = suspension.ks_per_ms * car0.ms, suspension.cs_per_ms * car0.ms
        parameters["ks/ms"] = (suspension.ks_per_ms, suspension.ks_per_ms_std)
        parameters["cs/ms"] = (suspension.cs_per_ms, suspension.cs_per_ms_std)
    elif method == "observer":
        raise CalibrationError("the accumulated spectra do not fix the suspension (ks/ms, "
                               "cs/ms) an observer needs")
    else:
        extra["suspension"] = "kept from the start file"
    kt = car0.ms / a
    car = QuarterCar(ms=car0.ms, mu=_physical_b(b, fs) * kt, ks=ks, cs=cs, kt=kt)
    if method == "tyre-force":
        leak = start.tyre_force.leak if start.method == "tyre-force" else DEFAULT_LEAK
        gain_file = GainFile.create_tyre_force(
            car, fs, TyreForceRecovery((a, b), leak), highpass=start.highpass,
            mode=start.filter.mode, latency_samples=start.filter.latency_samples)
    else:
        if start.method != "observer":
            raise CalibrationError("an observer needs gains (G, H): the start file is a "
                                   f"{start.method} file; start from an observer gain file")
        try:
            gain_file = GainFile.create(
                car, start.sensors, start.G, start.H, fs, highpass=start.highpass,
                mode=start.filter.mode, latency_samples=start.filter.latency_samples,
                policy=start.policy)
        except ValueError as error:
            raise CalibrationError(f"the start gains are unstable on the calibrated car "
                                   f"({error}); tune gains for it") from None
    problems = list(fit.problems)
    if problems and not force:
        raise UnreliableCalibration(
            f"the data cannot support a blind calibration: {'; '.join(problems)}. "
            f"(--force writes the file anyway, marked unreliable in its provenance)")
    how = ("speed diversity: the recovered road's spatial spectra made to agree across speed "
           "bins, each free in level and slope" if fit.method == "speed criterion" else
           "ISO 8608 power-law prior on the recovered road's spectrum")
    notes = (f"calibrated {method} car, blind from many drives ({how}; streamed spectra, "
             f"{accumulator.counts['drives']} drive(s), {accumulator.hours:.4g} h at {fs:g} "
             f"Hz); start car {car0.as_dict()} (start file sha256 "
             f"{start.fingerprint()[:12]}); "
             + ", ".join(f"{name} = {value:.6g} +- {std:.2g}"
                         for name, (value, std) in parameters.items())
             + f"; fleet: {extra['fleet']}")
    if problems:
        notes = f"UNRELIABLE (written with --force): {'; '.join(problems)}. " + notes
        extra["UNRELIABLE"] = "; ".join(problems)
    provenance = Provenance(optimiser="road_env.calibration blind fleet " + method
                            + (" UNRELIABLE" if problems else ""), notes=notes, seed=0)
    gain_file = replace(gain_file, provenance=provenance)
    return Calibration(gain_file=gain_file, method=method, kind="blind",
                       parameters=parameters, spectrum=fit.spectrum, notes=notes,
                       extra=extra, problems=tuple(problems))
