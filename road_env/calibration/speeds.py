"""Blind tyre ratios from speed diversity, without a road prior's shape.

What does not depend on the road is the car: its modes (body bounce near 1 Hz, wheel hop
near 10 Hz) stay fixed in Hz whatever the speed, while the road's features stay fixed in
cycles/m. Driven at several speeds, the same road's recovered spectrum, taken to spatial
frequency (``G(n) = v P(n v)``), must come out the same from every drive; a wrong
``a = ms/kt`` or ``b = mu/kt`` leaves the car's mode shapes in it, and those land at a
different spatial frequency at each speed. :func:`fit_tyre_ratios_across_speeds` chooses
``(a, b)`` that make the drives' spatial spectra agree (least squares of the binned log
spectra about their across-drive mean, 20 bins per decade of spatial frequency, each bin
where at least two drives see it), which holds for a road of any spectrum: bent, jointed,
a line spectrum. It needs drives at speeds at least :data:`MIN_SPEED_RATIO` apart.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.optimize
import scipy.special

from road_env.calibration.blind import _DriveSpectrum
from road_env.calibration.drives import MIN_BLIND_DURATION_S, CalibrationError, Drive, check_drives

__all__ = ["MIN_SPEED_RATIO", "SpeedFit", "SpeedSpectrum", "fit_speed_spectra",
           "fit_tyre_ratios_across_speeds", "segment_excess", "speed_diverse"]

#: Fastest over slowest speed needed for the criterion.
MIN_SPEED_RATIO = 1.3
#: Spatial-frequency bins per decade.
BINS_PER_DECADE = 20
#: Upper edge of the frequencies used, Hz (past the wheel hop, below most noise).
TOP_HZ = 30.0


def speed_diverse(drives: list[Drive] | tuple[Drive, ...]) -> bool:
    """Whether the drives' speeds span at least :data:`MIN_SPEED_RATIO`."""
    speeds = [d.speed for d in drives if d.speed is not None]
    return len(speeds) >= 2 and max(speeds) >= MIN_SPEED_RATIO * min(speeds)


@dataclass(frozen=True)
class SpeedFit:
    """Result of :func:`fit_tyre_ratios_across_speeds`: ``a = ms/kt``, ``b = mu/kt`` (s^2)
    with one-sigma uncertainties, and the fit's residual RMS in dB."""

    a: float
    b: float
    a_std: float
    b_std: float
    residual_db: float
    speeds: tuple[float, ...]


class SpeedSpectrum(Protocol):
    """What :func:`fit_speed_spectra` needs of one speed: a drive's whole record
    (:func:`fit_tyre_ratios_across_speeds`) or a speed bin's averaged windows
    (:mod:`road_env.calibration.fleet`).

    ``power(a, b)`` is the recovered road's periodogram ``|Z + a S + b U|^2`` (mean per
    window) at ``frequencies`` (Hz), ``noise(a, b)`` the accelerometer noise's expected
    share of it, ``scale`` turns it into a one-sided PSD (m^2/Hz), ``band`` is where the
    road prior holds (Hz), ``averages`` the periodograms averaged (1 for a whole record).
    """

    speed: float
    frequencies: np.ndarray
    band: tuple[float, float]
    scale: float
    averages: float

    def power(self, a: float, b: float) -> np.ndarray: ...

    def noise(self, a: float, b: float) -> np.ndarray: ...


class _WholeRecord:
    """A drive's :class:`~road_env.calibration.blind._DriveSpectrum` as a
    :class:`SpeedSpectrum`."""

    averages = 1.0

    def __init__(self, part: _DriveSpectrum, speed: float) -> None:
        self.speed = float(speed)
        self.frequencies = part.spectra.frequencies
        self.band = part.band
        self.scale = part.scale
        self.power = part.power
        self.noise = part.noise


def fit_tyre_ratios_across_speeds(drives: list[Drive] | tuple[Drive, ...],
                                  start: tuple[float, float], *,
                                  noise_std: float | None = None,
                                  gates: list[np.ndarray] | None = None) -> SpeedFit:
    """``ms/kt`` and ``mu/kt`` that make the recovered road's spatial spectrum agree across
    drives at different speeds (:func:`fit_speed_spectra` on the whole records).

    Parameters
    ----------
    drives : sequence of Drive
        Both accelerometers and the speed each, at speeds at least :data:`MIN_SPEED_RATIO`
        apart, over the same stretch of road.
    start : (float, float)
        Starting ``(a, b)``, s^2.
    noise_std : float, optional
        Accelerometer noise, m/s^2 per sample; estimated per drive by default.
    gates : list of numpy.ndarray, optional
        Per drive, bool ``(n_samples,)``: samples left out (held over, as
        :func:`road_env.calibration.events.gated` does), e.g. the wheel in the air.

    Raises
    ------
    CalibrationError
        Too short, one sensor, no speed, or speeds less than :data:`MIN_SPEED_RATIO` apart.
    """
    drives = check_drives(drives, need_both=True, need_speed=True, need_road=False,
                          min_duration=MIN_BLIND_DURATION_S)
    if not speed_diverse(drives):
        raise CalibrationError(f"the speed criterion needs drives at speeds at least "
                               f"{MIN_SPEED_RATIO:g} times apart")
    if gates is not None and len(gates) != len(drives):
        raise ValueError(f"{len(gates)} gates for {len(drives)} drives")
    parts = [_DriveSpectrum(drive, noise_std, gate)
             for drive, gate in zip(drives, gates or [None] * len(drives), strict=True)]
    return fit_speed_spectra([_WholeRecord(part, drive.speed)
                              for part, drive in zip(parts, drives, strict=True)], start)


def _shape_projection(cover: np.ndarray, weights: np.ndarray, shared: np.ndarray,
                      log_n: np.ndarray, degree: int) -> np.ndarray:
    """Orthonormal basis (cells x p) of the weighted design ``m_n + sum_j c_dj x_n^j``
    (``j = 0..degree``, ``x`` the centred log spatial frequency) over the covered cells
    (row-major): a mean per spatial bin, and a polynomial per speed but the first."""
    rows, cols = np.nonzero(cover)
    bins = np.flatnonzero(shared)
    column = {n: k for k, n in enumerate(bins)}
    n_groups = cover.shape[0]
    terms = degree + 1
    design = np.zeros((rows.size, bins.size + terms * (n_groups - 1)))
    design[np.arange(rows.size), [column[c] for c in cols]] = 1.0
    own = np.flatnonzero(rows > 0)
    first = bins.size + terms * (rows[own] - 1)
    x = (log_n - np.mean(log_n[bins])) / max(np.ptp(log_n[bins]), 1e-12)
    for j in range(terms):
        design[own, first + j] = x[cols[own]] ** j
    design *= weights[cover][:, None]
    u, singular, _ = np.linalg.svd(design, full_matrices=False)
    return u[:, singular > singular[0] * 1e-10]


def fit_speed_spectra(spectra: Sequence[SpeedSpectrum], start: tuple[float, float], *,
                      free_shape: int | None = None,
                      effective: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                      robust: float | None = None) -> SpeedFit:
    """The speed criterion on spectra at several speeds: ``(a, b)`` that make the binned
    log spatial spectra ``G(n) = v P(n v)`` agree about their across-speed mean (weighted
    by the periodogram values in each bin).

    Parameters
    ----------
    spectra : sequence of SpeedSpectrum
        One per speed (a drive, or a speed bin of many windows).
    start : (float, float)
        Starting ``(a, b)``, s^2.
    free_shape : int, optional
        Give each speed its own polynomial of this degree in log spatial frequency, added
        to its log spectrum (0: a level; 1: a level and a slope; 2: and a curvature): for
        speed bins that see different roads, rougher or smoother, of another waviness or
        bend. The car's modes, narrow and at another spatial frequency at each speed, are
        what is left to fit. None (the whole records of one road): no freedom.
    effective : callable, optional
        ``effective(ordinates, averages)``: the independent periodogram values a bin's mean
        holds (windows overlap, a taper correlates neighbouring ordinates). Given, the
        weights use it and the log of each bin's mean is freed of its bias
        ``psi(K) - log K`` (a mean of ``K`` exponential values; 1 dB at ``K = 2``, and
        ``K`` differs from speed to speed, so the bias would look like the car). None (the
        whole records): the ordinates, no correction.
    robust : float, optional
        Scale of a soft-L1 loss on the weighted residuals (None: least squares).
    """
    parts = list(spectra)
    speeds = [part.speed for part in parts]
    tops = [min(part.band[1], TOP_HZ) for part in parts]
    low = min(part.band[0] / part.speed for part in parts)
    high = max(top / part.speed for top, part in zip(tops, parts, strict=True))
    edges = np.geomspace(low, high, max(4, int(BINS_PER_DECADE * math.log10(high / low))) + 1)
    n_bins = edges.size - 1
    index, used = [], []
    for part, top in zip(parts, tops, strict=True):
        freqs = part.frequencies
        k = np.searchsorted(edges, freqs / part.speed) - 1
        ok = (k >= 0) & (k < n_bins) & (freqs <= top) & (freqs >= part.band[0])
        index.append(k[ok])
        used.append(ok)
    counts = np.array([np.bincount(k, minlength=n_bins) for k in index], dtype=float)
    shared = np.sum(counts > 0, axis=0) >= 2
    a0, b0 = (float(v) for v in start)

    def logs(a: float, b: float) -> np.ndarray:
        out = np.zeros(counts.shape)
        for row, (part, k, ok) in enumerate(zip(parts, index, used, strict=True)):
            power = part.power(a, b)
            clean = np.maximum(power - part.noise(a, b), 1e-3 * power)[ok]
            sums = np.bincount(k, weights=clean, minlength=n_bins)
            with np.errstate(divide="ignore", invalid="ignore"):
                out[row] = np.log(sums / counts[row] * part.speed / part.scale)
        return out

    cover = (counts > 0) & shared[None, :]
    averages = np.array([float(part.averages) for part in parts])
    bias = np.zeros(counts.shape)
    if effective is None:
        weights = np.sqrt(counts * averages[:, None])
    else:
        k_eff = np.maximum(effective(counts, averages[:, None]), 1.0)
        weights = np.sqrt(k_eff) * (counts > 0)
        bias = np.where(counts > 0, scipy.special.digamma(k_eff) - np.log(k_eff), 0.0)
    log_n = np.log(np.sqrt(edges[:-1] * edges[1:]))
    basis = (None if free_shape is None else
             _shape_projection(cover, weights, shared, log_n, int(free_shape)))

    def residuals(theta: np.ndarray) -> np.ndarray:
        values = logs(a0 * math.exp(theta[0]), b0 * math.exp(theta[1])) - bias
        if basis is not None:
            y = values[cover] * weights[cover]
            out = np.zeros(counts.shape)
            out[cover] = y - basis @ (basis.T @ y)
            return out.ravel()
        values = np.where(cover, values, 0.0)
        mean = np.sum(values * counts * cover, axis=0) / np.maximum(
            np.sum(counts * cover, axis=0), 1.0)
        return (np.where(cover, values - mean[None, :], 0.0) * weights).ravel()

    if robust is None:
        solution = scipy.optimize.least_squares(residuals, np.zeros(2), method="lm",
                                                x_scale=np.array([0.1, 0.1]))
    else:
        solution = scipy.optimize.least_squares(residuals, np.zeros(2), method="trf",
                                                loss="soft_l1", f_scale=robust,
                                                x_scale=np.array([0.1, 0.1]))
    jac = solution.jac
    n_used = int(cover.sum())
    fitted_means = int(shared.sum()) if basis is None else basis.shape[1]
    dof = max(n_used - 2 - fitted_means, 1)  # the bin means (and levels) are fitted too
    cov = float(solution.fun @ solution.fun) / dof * np.linalg.pinv(jac.T @ jac)
    a, b = a0 * math.exp(solution.x[0]), b0 * math.exp(solution.x[1])
    fitted = solution.fun.reshape(counts.shape)[cover] / weights[cover]
    return SpeedFit(a=a, b=b, a_std=a * math.sqrt(cov[0, 0]), b_std=b * math.sqrt(cov[1, 1]),
                    residual_db=10.0 / math.log(10.0) * float(np.sqrt(np.mean(fitted ** 2))),
                    speeds=tuple(float(v) for v in speeds))


#: Disjoint segments per drive whose separate speed fits test the stated sigma.
SCATTER_SEGMENTS = 3


def segment_excess(drives: list[Drive] | tuple[Drive, ...], fit: SpeedFit,
                   start: tuple[float, float], *, noise_std: float | None = None,
                   gates: list[np.ndarray] | None = None) -> tuple[float, float] | None:
    """RMS over disjoint segments of ``(segment ratio - fitted ratio) / segment sigma`` for
    ``a`` and ``b``: the k-th of up to :data:`SCATTER_SEGMENTS` segments of every drive
    (each at least :data:`MIN_BLIND_DURATION_S`) fitted together by the speed criterion.
    About 1 or below where the curvature's sigma is right; well above it where the fit
    follows features of the drives that are not the car's (the wheel in the air, a few
    large bumps). ``gates`` as for :func:`fit_tyre_ratios_across_speeds`. None with fewer
    than two segments fitted."""
    count = min(SCATTER_SEGMENTS, min(int(d.duration // MIN_BLIND_DURATION_S) for d in drives))
    z = []
    for k in range(count if count >= 2 else 0):
        pieces, piece_gates = [], []
        for index, drive in enumerate(drives):
            n = drive.n_samples
            span = slice(k * n // count, (k + 1) * n // count)
            pieces.append(Drive(drive.accelerations[:, span], drive.fs, drive.sensors,
                                drive.speed, name=f"{drive.name} [{k + 1}/{count}]"))
            piece_gates.append(None if gates is None else gates[index][span])
        try:
            piece = fit_tyre_ratios_across_speeds(
                pieces, start, noise_std=noise_std, gates=None if gates is None else piece_gates)
        except (CalibrationError, ValueError, np.linalg.LinAlgError):
            continue  # a segment too smooth or degenerate: no estimate
        if piece.a_std > 0 and piece.b_std > 0:
            z.append(((piece.a - fit.a) / piece.a_std, (piece.b - fit.b) / piece.b_std))
    if len(z) < 2:
        return None
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    return float(rms[0]), float(rms[1])
