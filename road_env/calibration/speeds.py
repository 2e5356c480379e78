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
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from road_env.calibration.blind import _DriveSpectrum
from road_env.calibration.drives import MIN_BLIND_DURATION_S, CalibrationError, Drive, check_drives

__all__ = ["MIN_SPEED_RATIO", "SpeedFit", "fit_tyre_ratios_across_speeds", "segment_excess",
           "speed_diverse"]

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


def fit_tyre_ratios_across_speeds(drives: list[Drive] | tuple[Drive, ...],
                                  start: tuple[float, float], *,
                                  noise_std: float | None = None,
                                  gates: list[np.ndarray] | None = None) -> SpeedFit:
    """``ms/kt`` and ``mu/kt`` that make the recovered road's spatial spectrum agree across
    drives at different speeds.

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
    tops = [min(part.band[1], TOP_HZ) for part in parts]
    low = min(part.band[0] / drive.speed for part, drive in zip(parts, drives, strict=True))
    high = max(top / drive.speed for top, drive in zip(tops, drives, strict=True))
    edges = np.geomspace(low, high, max(4, int(BINS_PER_DECADE * math.log10(high / low))) + 1)
    n_bins = edges.size - 1
    index, used = [], []
    for part, drive, top in zip(parts, drives, tops, strict=True):
        freqs = part.spectra.frequencies
        k = np.searchsorted(edges, freqs / drive.speed) - 1
        ok = (k >= 0) & (k < n_bins) & (freqs <= top)
        index.append(k[ok])
        used.append(ok)
    counts = np.array([np.bincount(k, minlength=n_bins) for k in index], dtype=float)
    shared = np.sum(counts > 0, axis=0) >= 2
    a0, b0 = (float(v) for v in start)

    def logs(a: float, b: float) -> np.ndarray:
        out = np.zeros(counts.shape)
        for row, (part, drive, k, ok) in enumerate(zip(parts, drives, index, used,
                                                       strict=True)):
            power = part.power(a, b)
            clean = np.maximum(power - part.noise(a, b), 1e-3 * power)[ok]
            sums = np.bincount(k, weights=clean, minlength=n_bins)
            with np.errstate(divide="ignore", invalid="ignore"):
                out[row] = np.log(sums / counts[row] * drive.speed / part.scale)
        return out

    cover = (counts > 0) & shared[None, :]
    weights = np.sqrt(counts)

    def residuals(theta: np.ndarray) -> np.ndarray:
        values = logs(a0 * math.exp(theta[0]), b0 * math.exp(theta[1]))
        values = np.where(cover, values, 0.0)
        mean = np.sum(values * counts * cover, axis=0) / np.maximum(
            np.sum(counts * cover, axis=0), 1.0)
        return (np.where(cover, values - mean[None, :], 0.0) * weights).ravel()

    solution = scipy.optimize.least_squares(residuals, np.zeros(2), method="lm",
                                            x_scale=np.array([0.1, 0.1]))
    jac = solution.jac
    n_used = int(cover.sum())
    dof = max(n_used - 2 - int(shared.sum()), 1)  # the bin means are fitted too
    cov = float(solution.fun @ solution.fun) / dof * np.linalg.pinv(jac.T @ jac)
    a, b = a0 * math.exp(solution.x[0]), b0 * math.exp(solution.x[1])
    fitted = solution.fun.reshape(counts.shape)[cover] / weights[cover]
    return SpeedFit(a=a, b=b, a_std=a * math.sqrt(cov[0, 0]), b_std=b * math.sqrt(cov[1, 1]),
                    residual_db=10.0 / math.log(10.0) * float(np.sqrt(np.mean(fitted ** 2))),
                    speeds=tuple(float(d.speed) for d in drives))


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
