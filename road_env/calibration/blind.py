"""Blind calibration: the car's ratios from its accelerometers and speed alone.

Tyre ratios ``a = ms/kt``, ``b = mu/kt`` (:func:`fit_tyre_ratios`). The tyre-force
recovery ``R = zu + a zs'' + b zu''`` is linear in ``(a, b)``, so its periodogram is a
quadratic form in them over the FFTs of the three signals, computed once. A wrong ``b``
leaves a wheel-hop-shaped peak or dip (8-12 Hz) in ``|R|^2``, a wrong ``a`` a body-mode
bump near 1 Hz. The road prior: ISO 8608, a power law ``c f^-w`` in time at constant speed
over the standard's waveband 0.011-2.83 cycles/m (``w = 2`` for ISO's waviness, fitted
here so other roads are served too). ``(log a, log b)`` and one ``(c, w)`` per drive are
fitted by least squares (Gauss-Newton, :func:`scipy.optimize.least_squares`) of the binned
log periodogram (1/30-decade bins) against the power law, with the accelerometer noise's
expected contribution removed first. Road events (joints, potholes: transients the prior
cannot tell from the car's modes) are found in the recovered road and gated out, and the
fit repeated (:mod:`road_env.calibration.events`). The uncertainty of each ratio is the
least-squares curvature scaled by the residual variance, widened where fits of disjoint
segments of the drives scatter more than it says.

Suspension ratios ``ks/ms``, ``cs/ms`` (:func:`fit_suspension_ratios`): the body's equation
``zs'' = (ks/ms) d + (cs/ms) d'`` with ``d = zu - zs`` holds whatever the road, so the two
accelerometers identify them by linear least squares on the band's Fourier coefficients
(the integrals end-matched, which removes their unknown constants exactly). For a
nonlinear suspension they are the equivalent linear rates the observer should run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.integrate
import scipy.optimize
import scipy.special

from road_env.calibration.drives import MIN_BLIND_DURATION_S, CalibrationError, Drive, check_drives
from road_env.calibration.events import gated, road_events
from road_env.calibration.spectra import BandSpectra, LogBins, accelerometer_noise_std
from road_env.tyre_force import TyreForceRecovery

__all__ = [
    "ISO8608_WAVEBAND",
    "SpectralFit",
    "SuspensionFit",
    "fit_suspension_ratios",
    "fit_tyre_ratios",
    "prior_band",
    "recovered_road",
    "recovered_spectrum",
    "wheel_travel",
]

#: ISO 8608's waveband, cycles/m: where the road prior (a power law) is stated.
ISO8608_WAVEBAND = (0.011, 2.83)
#: Frequency band of the spectral fit, Hz, before the speed's waveband limits it: above
#: the 0.5 Hz high-pass, past the wheel hop.
FIT_BAND_HZ = (0.6, 40.0)
#: Log bins per decade of the spectral fit.
BINS_PER_DECADE = 30
#: Bins over which the residual is smoothed to tell a bent spectrum from scatter.
SMOOTH_BINS = 10
#: A bin whose expected accelerometer noise exceeds this share of its power is not used.
NOISE_SHARE = 0.3
#: Disjoint segments per drive whose separate fits test the stated sigma.
SCATTER_SEGMENTS = 3
#: Suspension band, Hz: the body mode and the wheel hop, where the suspension force shows.
SUSPENSION_BAND_HZ = (0.6, 15.0)


def prior_band(speed: float, fs: float, band: tuple[float, float] = FIT_BAND_HZ
               ) -> tuple[float, float]:
    """The band (Hz) where the road prior holds at ``speed``: ``FIT_BAND_HZ`` within the
    ISO 8608 waveband in time and below 0.4 ``fs``."""
    low = max(band[0], speed * ISO8608_WAVEBAND[0])
    high = min(band[1], speed * ISO8608_WAVEBAND[1], 0.4 * fs)
    return low, high


def wheel_travel(unsprung: np.ndarray, fs: float) -> np.ndarray:
    """``zu`` from ``zu''`` as the tyre-force recovery integrates it (exact double integral,
    first-order hold, from rest; :meth:`road_env.TyreForceRecovery.integrator`)."""
    return TyreForceRecovery((1.0, 1.0), leak=0.0).integrator(fs).simulate(unsprung)[0]


@dataclass(frozen=True)
class SpectralFit:
    """Result of :func:`fit_tyre_ratios`.

    Attributes
    ----------
    a, b : float
        ``ms/kt`` and ``mu/kt`` in s^2, as the recovery should use them (the runtime's
        double integration included).
    a_std, b_std : float
        One-sigma uncertainties, s^2: the least-squares curvature's, times
        ``segment_excess`` where that is above 1.
    waviness : tuple of float
        Fitted ``w`` per drive.
    residual_db_start, residual_db : float
        RMS deviation of the binned recovered-road spectrum from its power law, dB, with
        the starting ratios and with the fitted ones (the spectrum check).
    noise_std : tuple of float
        Accelerometer noise used per drive, m/s^2.
    bands : tuple of (float, float)
        Frequency band fitted per drive, Hz.
    spectra : tuple
        Per drive ``(bin frequencies Hz, PSD start, PSD fitted, power law fitted)`` for plots,
        PSD in m^2/Hz.
    systematic_db, random_db : float
        RMS of the log-spectrum residual smoothed over :data:`SMOOTH_BINS` bins, dB, and
        what the periodogram's scatter alone would leave after that smoothing.
    scatter_ratio : float
        The residual's scatter about its smoothed form over a random periodogram's (about
        1 for a measured road; near 0 for one synthesised with exact amplitudes).
    event_share : tuple of float
        Per drive, the share of samples in road events gated out of the fit (empty when
        none was found: the fit is the ungated one).
    ungated : SpectralFit, optional
        The fit before the events were gated out, where some were (its prior must hold
        too: :func:`road_env.calibration.reliability.blind_problems`).
    bent : SpectralFit, optional
        The same fit with each drive's baseline free to bend (a curvature in log-log).
    prior_shift : (float, float)
        How far the straight power-law prior moved ``(log a, log b)`` from the bent fit's
        answer, in sigmas of their difference (the bent fit's variance less the straight
        fit's, as for nested least squares): near 0 where the road is one power law,
        several where it bends and the prior has biased the ratios.
    segment_excess : (float, float), optional
        RMS of the deviations of ``(a, b)`` fitted on disjoint segments of the drives
        (:data:`SCATTER_SEGMENTS` per drive) from the drives' ``(a, b)``, each over the
        segment's own sigma: about 1 or below where the stated sigma is right.
    usable : tuple
        Per drive ``(bin frequencies Hz, bool: above the noise at the fitted ratios)``.
    misfit : float
        Mean square of the weighted log-spectrum residuals over what a road that is a power
        law would leave by the periodogram's own scatter alone (the log of a mean of ``K``
        exponential variables has variance ``trigamma(K)``): about 1 when the data
        support the prior, well above it when the recovered road is not a power law.
    """

    a: float
    b: float
    a_std: float
    b_std: float
    waviness: tuple[float, ...]
    residual_db_start: float
    residual_db: float
    noise_std: tuple[float, ...]
    bands: tuple[tuple[float, float], ...]
    spectra: tuple
    misfit: float = 1.0
    systematic_db: float = 0.0
    random_db: float = 0.0
    usable: tuple = ()
    scatter_ratio: float = 1.0
    event_share: tuple[float, ...] = ()
    ungated: SpectralFit | None = None
    segment_excess: tuple[float, float] | None = None
    bent: SpectralFit | None = None
    prior_shift: tuple[float, float] = (0.0, 0.0)


class _DriveSpectrum:
    """The quadratic form ``|Z + a S + b U|^2 - noise`` of one drive, binned."""

    def __init__(self, drive: Drive, noise_std: float | None,
                 events: np.ndarray | None = None) -> None:
        if drive.speed is None:
            raise CalibrationError(f"{drive.name}: no speed")
        sprung, unsprung = drive.accelerations
        self.band = prior_band(drive.speed, drive.fs)
        if self.band[1] / self.band[0] < 10:
            raise CalibrationError(
                f"{drive.name}: at {drive.speed:g} m/s and {drive.fs:g} Hz the road prior "
                f"holds only in {self.band[0]:.3g}-{self.band[1]:.3g} Hz, less than a decade: "
                f"too slow or too coarse a sample rate for a blind calibration")
        signals = np.stack([wheel_travel(unsprung, drive.fs), sprung, unsprung])
        self.events = np.zeros(signals.shape[-1], dtype=bool) if events is None else events
        self.event_share = float(self.events.mean())
        signals = gated(signals, self.events)
        self.spectra = BandSpectra.of(signals, drive.fs, self.band)
        self.bins = LogBins.over(self.spectra.frequencies, self.band, BINS_PER_DECADE)
        self.noise_std = (accelerometer_noise_std(sprung, drive.fs) if noise_std is None
                          else float(noise_std))
        # The double integrator's response, -1/w^2 in the band (to within 2 % below
        # 0.4 fs): what it makes of the unsprung accelerometer's noise.
        w = 2.0 * np.pi * self.spectra.frequencies
        self._h2 = -1.0 / (w * w)
        # The gating holds the signals over the events: the noise's power falls with the
        # share of increments kept.
        self._n = self.spectra.n_samples * (1.0 - self.event_share)
        self.scale = drive.fs * self.spectra.n_samples / 2.0  # |X|^2 to a one-sided PSD

    def noise(self, a: float, b: float) -> np.ndarray:
        return self._n * self.noise_std ** 2 * ((self._h2 + b) ** 2 + a * a)

    def power(self, a: float, b: float) -> np.ndarray:
        z, s, u = self.spectra.spectra
        r = z + a * s + b * u
        return r.real ** 2 + r.imag ** 2

    def binned(self, a: float, b: float) -> np.ndarray:
        power = self.power(a, b)
        clean = np.maximum(power - self.noise(a, b), 1e-3 * power)
        return self.bins.mean(clean) / self.scale

    def usable(self, a: float, b: float) -> np.ndarray:
        """Bins whose noise share is below :data:`NOISE_SHARE`."""
        return self.bins.mean(self.noise(a, b)) < NOISE_SHARE * self.bins.mean(self.power(a, b))


def _power_law_fit(log_psd: np.ndarray, log_f: np.ndarray, weights: np.ndarray
                   ) -> tuple[float, float, np.ndarray]:
    """Weighted straight line ``log P = c - w log f``; ``(c, w, residuals)``."""
    design = np.stack([np.ones_like(log_f), -log_f], axis=1) * weights[:, None]
    coef, *_ = np.linalg.lstsq(design, log_psd * weights, rcond=None)
    return float(coef[0]), float(coef[1]), log_psd - coef[0] + coef[1] * log_f


def fit_tyre_ratios(drives: list[Drive] | tuple[Drive, ...], start: tuple[float, float], *,
                    noise_std: float | None = None,
                    gate_events: bool = True) -> SpectralFit:
    """Blind ``ms/kt`` and ``mu/kt`` that make the recovered road's spectrum a power law.

    Parameters
    ----------
    drives : sequence of Drive
        Both accelerometers and the speed each; fitted jointly (shared ratios, one power
        law per drive).
    start : (float, float)
        Starting ``(a, b)``, s^2 (the start gain file's car).
    noise_std : float, optional
        Accelerometer noise, m/s^2 per sample, the same on both channels; estimated from
        the sprung channel's high-frequency floor by default.
    gate_events : bool
        Find road events (joints, potholes:
        :func:`road_env.calibration.events.road_events`) in the road recovered with the
        first fit's ratios, and fit again with them gated out
        (:func:`road_env.calibration.events.gated`). A drive without events is fitted
        once, unchanged.

    Raises
    ------
    CalibrationError
        Too short, one sensor, no speed, or too smooth (the road's response is under the
        accelerometer noise in most of the band).
    """
    drives = check_drives(drives, need_both=True, need_speed=True, need_road=False,
                          min_duration=MIN_BLIND_DURATION_S)
    a0, b0 = (float(v) for v in start)
    parts = [_DriveSpectrum(drive, noise_std) for drive in drives]
    fit = ungated = _fit_parts(parts, drives, a0, b0)
    events = [part.events for part in parts]
    if gate_events:
        events = [road_events(recovered_road(drive, fit.a, fit.b), drive.fs)
                  for drive in drives]
        if any(e.any() for e in events):
            parts = [_DriveSpectrum(drive, part.noise_std, e)
                     for drive, part, e in zip(drives, parts, events, strict=True)]
            fit = dataclasses.replace(_fit_parts(parts, drives, a0, b0), ungated=ungated,
                                      event_share=tuple(float(e.mean()) for e in events))
    # The curvature's sigma trusts the bins to be independent and the prior exact. Fitted
    # alone, disjoint segments of the drives scatter about the drives' ratios by their own
    # (larger) sigmas where that holds, by more where it does not: the stated sigma grows
    # by that excess (a Birge ratio; measured on the road set: 87 % of the ratios within
    # 2 sigma -> 94 %, one drive each; 0.6-1.6 on the idealised
    # drives of tests/test_calibration.py, whose spread test still passes).
    # The same fit with a baseline free to bend: the body mode and the wheel hop are
    # local features a curvature across the band cannot mimic, so where the road is one
    # power law the ratios stay; where it bends, the straight prior had moved them.
    try:
        bent = _fit_parts(parts, drives, a0, b0, bend=True)
    except (ValueError, np.linalg.LinAlgError):
        bent = None
    if bent is not None:
        fit = dataclasses.replace(fit, bent=bent, prior_shift=_prior_shift(fit, bent))
    excess = _segment_excess(drives, parts, events, fit, a0, b0)
    if excess is not None:
        fit = dataclasses.replace(fit, a_std=fit.a_std * max(1.0, excess[0]),
                                  b_std=fit.b_std * max(1.0, excess[1]),
                                  segment_excess=excess)
    return fit


def _prior_shift(straight: SpectralFit, bent: SpectralFit) -> tuple[float, float]:
    """``(log a, log b)`` of the straight fit less the bent one's, over the sigma of that
    difference (the nested fit's variance less the straight one's; the bent fit's alone
    where that is not larger)."""
    shifts = []
    for value, std, bent_value, bent_std in ((straight.a, straight.a_std, bent.a, bent.a_std),
                                             (straight.b, straight.b_std, bent.b, bent.b_std)):
        var_s, var_b = (std / value) ** 2, (bent_std / bent_value) ** 2
        var = var_b - var_s if var_b > var_s else var_b
        shifts.append(math.log(value / bent_value) / math.sqrt(var) if var > 0 else 0.0)
    return shifts[0], shifts[1]


def _segment_excess(drives: tuple[Drive, ...], parts: list[_DriveSpectrum],
                    events: list[np.ndarray], fit: SpectralFit, a0: float, b0: float
                    ) -> tuple[float, float] | None:
    """RMS over disjoint segments of the drives (up to :data:`SCATTER_SEGMENTS` per
    drive, each at least the shortest blind drive, fitted alone with the drive's noise
    level and events) of ``(segment ratio - fitted ratio) / segment sigma``, for ``a`` and
    ``b``; None with fewer than two segments fitted."""
    z = []
    for drive, part, drive_events in zip(drives, parts, events, strict=True):
        n = drive.accelerations.shape[-1]
        count = min(SCATTER_SEGMENTS, int(drive.duration // MIN_BLIND_DURATION_S))
        if count < 2:
            continue
        for k in range(count):
            span = slice(k * n // count, (k + 1) * n // count)
            segment = dataclasses.replace(drive, accelerations=drive.accelerations[:, span],
                                          road=None, name=f"{drive.name} [{k + 1}/{count}]")
            try:
                piece = _fit_parts([_DriveSpectrum(segment, part.noise_std,
                                                   drive_events[span])], (segment,), a0, b0)
            except (CalibrationError, ValueError, np.linalg.LinAlgError):
                continue  # a smooth segment, or one whose fit is degenerate: no estimate
            if not (piece.a_std > 0 and piece.b_std > 0):
                continue
            z.append(((piece.a - fit.a) / piece.a_std, (piece.b - fit.b) / piece.b_std))
    if len(z) < 2:
        return None
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    return float(rms[0]), float(rms[1])


def recovered_road(drive: Drive, a: float, b: float) -> np.ndarray:
    """The tyre-force recovered road ``zu + a zs'' + b zu''`` of ``drive``, m (before the
    high-pass; ``zu`` integrated from rest)."""
    sprung, unsprung = drive.accelerations
    return wheel_travel(unsprung, drive.fs) + a * sprung + b * unsprung


def _fit_parts(parts: list[_DriveSpectrum], drives: tuple[Drive, ...], a0: float, b0: float,
               *, bend: bool = False) -> SpectralFit:
    """The power-law fit of :func:`fit_tyre_ratios` over the drives' binned spectra; with
    ``bend``, each drive's baseline also has a curvature ``q (log f - mean)^2`` (a spectrum
    free to bend, :attr:`SpectralFit.bent`)."""
    masks, weights, logs = [], [], []
    for part, drive in zip(parts, drives, strict=True):
        mask = part.usable(a0, b0)
        if mask.mean() < 0.5:
            raise CalibrationError(
                f"{drive.name}: too smooth: in {100 * (1 - mask.mean()):.0f} % of "
                f"{part.band[0]:.3g}-{part.band[1]:.3g} Hz the road's response is below the "
                f"accelerometer noise ({part.noise_std:.3g} m/s^2); a rougher or faster drive "
                f"is needed")
        masks.append(mask)
        weights.append(np.sqrt(part.bins.counts[mask]))
        logs.append(part.bins.centres[mask])

    per = 3 if bend else 2  # baseline coefficients per drive
    curves = [(x - x.mean()) ** 2 for x in logs]

    def baseline(theta: np.ndarray, k: int) -> np.ndarray:
        c, w = theta[2 + per * k], theta[3 + per * k]
        line = c - w * logs[k]
        return line + theta[4 + per * k] * curves[k] if bend else line

    def residuals(theta: np.ndarray) -> np.ndarray:
        a, b = a0 * math.exp(theta[0]), b0 * math.exp(theta[1])
        out = []
        for k, part in enumerate(parts):
            log_psd = np.log(part.binned(a, b)[masks[k]])
            out.append(weights[k] * (log_psd - baseline(theta, k)))
        return np.concatenate(out)

    theta0 = [0.0, 0.0]
    start_residuals = []
    for k, part in enumerate(parts):
        c, w, res = _power_law_fit(np.log(part.binned(a0, b0)[masks[k]]), logs[k], weights[k])
        theta0 += [c, w, 0.0] if bend else [c, w]
        start_residuals.append(res)
    scale = [1.0, 0.1, 0.1] if bend else [1.0, 0.1]
    solution = scipy.optimize.least_squares(
        residuals, np.array(theta0), x_scale=np.array([0.1, 0.1] + scale * len(parts)),
        method="lm")
    jac = solution.jac
    dof = max(jac.shape[0] - jac.shape[1], 1)
    variance = float(solution.fun @ solution.fun) / dof
    cov = variance * np.linalg.pinv(jac.T @ jac)
    a, b = a0 * math.exp(solution.x[0]), b0 * math.exp(solution.x[1])
    to_db = 10.0 / math.log(10.0)
    all_weights = np.concatenate(weights)
    fitted = solution.fun / all_weights
    spectra = []
    for k, part in enumerate(parts):
        f = np.exp(part.bins.centres)
        c, w = solution.x[2 + per * k], solution.x[3 + per * k]
        law = c - w * np.log(f)
        if bend:
            law = law + solution.x[4 + per * k] * (np.log(f) - logs[k].mean()) ** 2
        spectra.append((f, part.binned(a0, b0), part.binned(a, b), np.exp(law)))
    counts = np.concatenate([part.bins.counts[mask] for part, mask in
                             zip(parts, masks, strict=True)]).astype(float)
    expected = float(np.mean(counts * scipy.special.polygamma(1, counts)))
    misfit = float(np.mean(solution.fun ** 2)) / expected
    # The residual's systematic part: smoothed over SMOOTH_BINS bins (a third of a
    # decade), where a bent spectrum keeps its shape and the periodogram's scatter
    # averages out; with the level that scatter alone would leave after the smoothing.
    smooth, scatter, rough, start_k = [], [], [], 0
    kernel = np.ones(SMOOTH_BINS) / SMOOTH_BINS
    for k, mask in enumerate(masks):
        m = int(mask.sum())
        res = fitted[start_k:start_k + m]
        start_k += m
        if m >= SMOOTH_BINS:
            smoothed = np.convolve(res, kernel, mode="valid")
            smooth.append(smoothed)
            var = scipy.special.polygamma(1, parts[k].bins.counts[mask].astype(float))
            scatter.append(np.convolve(var, kernel / SMOOTH_BINS, mode="valid"))
            centre = slice(SMOOTH_BINS // 2, SMOOTH_BINS // 2 + smoothed.size)
            rough.append((res[centre] - smoothed) ** 2 / var[centre])
    systematic = to_db * float(np.sqrt(np.mean(np.concatenate(smooth) ** 2))) if smooth else 0.0
    random_level = to_db * float(np.sqrt(np.mean(np.concatenate(scatter)))) if scatter else 0.0
    # The scatter about the smoothed residual over a random periodogram's (about 1; near 0
    # for a road synthesised with exact amplitudes): what the smoothed level is held to.
    scatter_ratio = float(np.mean(np.concatenate(rough))) if rough else 1.0
    return SpectralFit(
        misfit=misfit, systematic_db=systematic, random_db=random_level,
        scatter_ratio=scatter_ratio,
        usable=tuple((np.exp(part.bins.centres), part.usable(a, b)) for part in parts),
        a=a, b=b, a_std=a * math.sqrt(cov[0, 0]), b_std=b * math.sqrt(cov[1, 1]),
        waviness=tuple(float(solution.x[3 + per * k]) for k in range(len(parts))),
        residual_db_start=to_db * float(np.sqrt(np.mean(np.concatenate(start_residuals) ** 2))),
        residual_db=to_db * float(np.sqrt(np.mean(fitted ** 2))),
        noise_std=tuple(part.noise_std for part in parts),
        bands=tuple(part.band for part in parts), spectra=tuple(spectra))


@dataclass(frozen=True)
class SuspensionFit:
    """Result of :func:`fit_suspension_ratios`: ``ks/ms`` (s^-2) and ``cs/ms`` (s^-1) with
    one-sigma uncertainties, and the share of the body acceleration they explain."""

    ks_per_ms: float
    cs_per_ms: float
    ks_per_ms_std: float
    cs_per_ms_std: float
    explained: float


def _integrals(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second integrals of ``x`` (trapezoid; the constants do not matter: the
    records are end-matched afterwards)."""
    dt = 1.0 / fs
    first = scipy.integrate.cumulative_trapezoid(x, dx=dt, initial=0.0)
    second = scipy.integrate.cumulative_trapezoid(first, dx=dt, initial=0.0)
    # Trapezoid integrals run ahead of the exact ones by (dt^2/12) x' and (dt^2/6) x to
    # leading order; remove that so the fit is exact to O(dt^4).
    return first - dt * dt / 12.0 * np.gradient(x, dt), second - dt * dt / 6.0 * x


def fit_suspension_ratios(drives: list[Drive] | tuple[Drive, ...]) -> SuspensionFit:
    """``ks/ms`` and ``cs/ms`` from the two accelerometers, whatever the road.

    Raises
    ------
    CalibrationError
        Too short, or one sensor where two are needed.
    """
    drives = check_drives(drives, need_both=True, need_speed=False, need_road=False,
                          min_duration=MIN_BLIND_DURATION_S)
    rows, targets = [], []
    for drive in drives:
        sprung, unsprung = drive.accelerations
        rate, deflection = _integrals(unsprung - sprung, drive.fs)
        band = (SUSPENSION_BAND_HZ[0], min(SUSPENSION_BAND_HZ[1], 0.4 * drive.fs))
        spectra = BandSpectra.of(np.stack([sprung, deflection, rate]), drive.fs, band)
        s, d, v = spectra.spectra
        rows.append(np.stack([d, v], axis=1))
        targets.append(s)
    design = np.concatenate(rows)
    target = np.concatenate(targets)
    real_design = np.concatenate([design.real, design.imag])
    real_target = np.concatenate([target.real, target.imag])
    coef, *_ = np.linalg.lstsq(real_design, real_target, rcond=None)
    residual = real_target - real_design @ coef
    dof = max(real_design.shape[0] - 2, 1)
    cov = float(residual @ residual) / dof * np.linalg.inv(real_design.T @ real_design)
    explained = 1.0 - float(residual @ residual) / float(real_target @ real_target)
    if not (coef[0] > 0 and coef[1] > 0):
        raise CalibrationError(f"the suspension fit gave ks/ms = {coef[0]:.4g}, cs/ms = "
                               f"{coef[1]:.4g}: not a spring and damper (are the channels "
                               f"swapped?)")
    return SuspensionFit(float(coef[0]), float(coef[1]), float(math.sqrt(cov[0, 0])),
                         float(math.sqrt(cov[1, 1])), explained)


def recovered_spectrum(drive: Drive, ratios: list[tuple[float, float]],
                       noise_std: float | None = None
                       ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Binned PSD (m^2/Hz, noise removed) of the tyre-force recovered road of ``drive`` for
    each ``(a, b)`` in ``ratios``, at the bin frequencies (Hz) it returns first: the
    spectrum check before and after a calibration."""
    part = _DriveSpectrum(drive, noise_std)
    return np.exp(part.bins.centres), [part.binned(a, b) for a, b in ratios]
