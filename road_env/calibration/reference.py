"""Reference calibration: the car from drives with a surveyed road profile.

Tyre ratios (:func:`reference_tyre_ratios`): the tyre force gives, while the tyre is on the
road, ``hp(zr - zu) = a hp(zs'') + b hp(zu'')`` with ``zu`` double-integrated as the
recovery does and ``hp`` the comparison's zero-phase high-pass (which removes the
integration constants): linear least squares, exact on noise-free linear data. Where the
tyre leaves the road (:func:`road_env.calibration.liftoff.airborne_mask` at the fitted
``mu/ms``), the high-pass would spread each flight's error over its neighbours: the fit
then runs on the contact samples alone, low-passed, each run of them less its own line,
mask and fit iterated to a fixed point.

Observer car (:func:`reference_observer_ratios`): the observer's dynamics depend on the car
only through ``ks/ms``, ``cs/ms``, ``kt/ms`` and ``mu/ms``, and its recovered road is not
linear in them, so they are searched by an optimiser plug-in
(:mod:`optimizers.registry`) minimising the relative squared error of the high-passed
recovered road against the surveyed one, the observer's gains held at the start file's.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from road_env.calibration.blind import wheel_travel
from road_env.calibration.drives import (
    MIN_REFERENCE_DURATION_S,
    CalibrationError,
    Drive,
    check_drives,
)
from road_env.calibration.liftoff import airborne_mask, spread_mask
from road_env.calibration.spectra import accelerometer_noise_std
from road_env.filters import HighPass
from road_env.gains import _check_range, _LogBox
from road_env.observer import RecoveryObserver
from road_env.statespace import quarter_car_model, sensor_names
from road_env.vehicle import QuarterCar

__all__ = ["CarRatioBounds", "ObserverReferenceFit", "ReferenceFit", "car_from_ratios",
           "car_ratios", "reference_observer_ratios", "reference_tyre_ratios"]

#: Seconds dropped at each end of a drive: the zero-phase high-pass settles there.
EDGE_S = 2.0
#: Upper edge of the reference fit's band, Hz: past the wheel hop, below most noise.
LOWPASS_HZ = 25.0
#: Names of the observer's car ratios, in vector order.
RATIO_NAMES = ("ks/ms", "cs/ms", "kt/ms", "mu/ms")


def car_ratios(car: QuarterCar) -> np.ndarray:
    """``[ks/ms, cs/ms, kt/ms, mu/ms]``: all the observer's dynamics depend on."""
    return np.array([car.ks / car.ms, car.cs / car.ms, car.kt / car.ms, car.mu / car.ms])


def car_from_ratios(ratios: np.ndarray, ms: float) -> QuarterCar:
    """The car of these ratios with sprung mass ``ms`` (the scale no acceleration shows)."""
    ks, cs, kt, mu = (float(r) * ms for r in ratios)
    return QuarterCar(ms=float(ms), mu=mu, ks=ks, cs=cs, kt=kt)


@dataclass(frozen=True)
class ReferenceFit:
    """``(a, b)`` of :func:`reference_tyre_ratios` with one-sigma uncertainties, the RMS
    residual (m) and the share of samples dropped as tyre lift-off."""

    a: float
    b: float
    a_std: float
    b_std: float
    residual_rms: float
    lift_off_share: float


def _band_filter(highpass: HighPass, fs: float) -> tuple[np.ndarray, float, float]:
    """The fit's zero-phase band (the high-pass, then a low-pass at :data:`LOWPASS_HZ`) as
    second-order sections, with the white-noise power it passes per unit variance
    (``mean |H|^2``) and the same weighted by ``1/w^2`` (the double integral's share)."""
    low = scipy.signal.butter(4, min(LOWPASS_HZ, 0.4 * fs), fs=fs, output="sos")
    sos = np.concatenate([highpass.sos(fs), low])
    freqs = np.fft.rfftfreq(1 << 16, 1.0 / fs)[1:]
    _, response = scipy.signal.sosfreqz(sos, worN=freqs, fs=fs)
    power = np.abs(response) ** 4  # forward and backward
    # mean over the whole two-sided grid (DC excluded: the high-pass removes it)
    return sos, float(np.mean(power)), float(np.mean(power / (2 * np.pi * freqs) ** 2))


def _low_filter(fs: float) -> tuple[np.ndarray, np.ndarray]:
    """The gapped fit's zero-phase low-pass at :data:`LOWPASS_HZ` and the autocorrelation
    of white noise of unit variance after it, ``r[d]`` for lags ``d >= 0``."""
    cutoff = min(LOWPASS_HZ, 0.4 * fs)
    sos = scipy.signal.butter(4, cutoff, fs=fs, output="sos")
    n = 1 << 16
    _, response = scipy.signal.sosfreqz(sos, worN=np.fft.rfftfreq(n, 1.0 / fs), fs=fs)
    lags = np.fft.irfft(np.abs(response) ** 4, n)  # forward and backward
    return sos, lags[:round(8.0 * fs / cutoff)]  # the rest is below 1e-4 of r[0]


def _pieces(keep: np.ndarray, longest: int, shortest: int) -> list[tuple[int, int]]:
    """The runs of ``keep``, cut into pieces of at most ``longest`` samples; pieces
    shorter than ``shortest`` dropped."""
    edges = np.diff(np.concatenate([[0], keep.astype(np.int8), [0]]))
    out = []
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                           strict=True):
        cuts = np.linspace(start, stop, math.ceil((stop - start) / longest) + 1).round()
        out += [(int(lo), int(hi)) for lo, hi in itertools.pairwise(cuts)
                if hi - lo >= shortest]
    return out


def _detrended(rows: np.ndarray, pieces: list[tuple[int, int]], lags: np.ndarray
               ) -> tuple[np.ndarray, float]:
    """``rows`` ``(n, k)`` over the pieces, each piece less its least-squares line, and the
    low-passed white noise's expected power left per unit variance (the lines take some)."""
    parts, noise = [], 0.0
    for lo, hi in pieces:
        m = hi - lo
        t = np.arange(m) - (m - 1) / 2.0
        q = np.stack([np.full(m, 1.0 / math.sqrt(m)), t / math.sqrt(max(t @ t, 1e-300))], 1)
        block = rows[lo:hi]
        parts.append(block - q @ (q.T @ block))
        # E|P n|^2 = m r0 - sum over the two lines of q' R q (R Toeplitz of r): each is
        # r0 + 2 sum_d r[d] sum_i q_i q_(i+d).
        d = np.arange(1, min(m, lags.size))
        pairs = (m - d) / m + np.correlate(t, t, "full")[m:m + d.size] / max(t @ t, 1e-300)
        noise += (m - 2) * lags[0] - 2.0 * float(pairs @ lags[d])
    return np.concatenate(parts), noise


def _contact(loads: list[np.ndarray], coef: np.ndarray, sigmas: list[float],
             fs: float) -> list[np.ndarray]:
    """Per drive, the samples in contact with the road at ratios ``coef``: the airborne
    test of :func:`road_env.calibration.liftoff.airborne_mask` at ``mu/ms = b/a`` (its
    load and noise margins), widened by :data:`~road_env.calibration.liftoff.MARGIN_S`
    (the low-pass spreads a lift-off over its neighbours)."""
    mu_per_ms = float(coef[1] / coef[0])
    if not (math.isfinite(mu_per_ms) and mu_per_ms > 0):
        raise CalibrationError(f"the tyre fit gave ms/kt {coef[0]:.3g}, mu/kt {coef[1]:.3g} "
                               f"s^2: not a car; the drive does not show the tyre")
    return [~spread_mask(airborne_mask(load, mu_per_ms, noise_std=sigma), fs)
            for load, sigma in zip(loads, sigmas, strict=True)]


def reference_tyre_ratios(drives: list[Drive] | tuple[Drive, ...],
                          highpass: HighPass | None = None, iterations: int = 8,
                          noise_std: float | None = None) -> ReferenceFit:
    """``ms/kt`` and ``mu/kt`` by least squares against surveyed profiles.

    The three signals are band-passed alike (the comparison's high-pass, a low-pass at
    :data:`LOWPASS_HZ`), which keeps the tyre-force identity exact and most of the
    accelerometer noise out. The noise that remains would bias the ratios towards zero
    (errors in the regressors); its expected share of the normal equations is removed
    (the noise level estimated as :func:`road_env.calibration.spectra.accelerometer_noise_std`
    does, or ``noise_std``).

    Where the tyre leaves the road (:func:`road_env.calibration.liftoff.airborne_mask`
    at the fitted ``mu/ms``, mask and fit iterated to a fixed point), the identity fails
    and a high-pass would spread each flight's error over a second of good samples
    around it. The fit then runs on the contact samples alone: low-passed only, each run
    of them (cut into pieces of ``0.5 / cutoff_hz`` seconds at most) less its own
    least-squares line in place of the high-pass.

    Raises
    ------
    CalibrationError
        Too short, one sensor where two are needed, no profile, or a fit that is not a
        car or keeps no stretch of contact to fit on.
    """
    drives = check_drives(drives, need_both=True, need_speed=False, need_road=True,
                          min_duration=MIN_REFERENCE_DURATION_S)
    highpass = HighPass() if highpass is None else highpass
    fs = drives[0].fs
    sos, noise_share, integral_share = _band_filter(highpass, fs)
    targets, regressors, loads, noise_bias = [], [], [], np.zeros((2, 2))
    cross_bias = np.zeros(2)
    sigmas, raws, windows = [], [], []
    for drive in drives:
        sprung, unsprung = drive.accelerations
        edge = min(round(EDGE_S * drive.fs), drive.n_samples // 4)
        window = slice(edge, drive.n_samples - edge)
        raw = np.stack([drive.road - wheel_travel(unsprung, drive.fs), sprung, unsprung])
        rows = scipy.signal.sosfiltfilt(sos, raw, axis=-1, padtype=None)[:, window]
        targets.append(rows[0])
        regressors.append(rows[1:].T)
        loads.append(raw[1:, window])
        sigma = accelerometer_noise_std(sprung, drive.fs) if noise_std is None else noise_std
        n = window.stop - window.start
        noise_bias += n * sigma ** 2 * noise_share * np.eye(2)
        # y holds -I2(noise of zu''), the b column that noise: they correlate.
        cross_bias[1] += n * sigma ** 2 * integral_share
        sigmas.append(float(sigma))
        raws.append(raw)
        windows.append(window)
    y, x = np.concatenate(targets), np.concatenate(regressors)
    coef = np.linalg.solve(x.T @ x - noise_bias, x.T @ y - cross_bias)
    contact = _contact(loads, coef, sigmas, fs)
    if all(keep.all() for keep in contact):  # no lift-off: the band-pass fit stands
        residual = y - x @ coef
        dof = max(y.size - 2, 1)
        # Band-passed samples are correlated: count the independent ones (2 per Hz of band).
        independent = max(2.0 * (min(LOWPASS_HZ, 0.4 * fs) - highpass.cutoff_hz) / fs, 1e-3)
        cov = float(residual @ residual) / dof / independent * np.linalg.inv(x.T @ x)
        return ReferenceFit(float(coef[0]), float(coef[1]), float(math.sqrt(cov[0, 0])),
                            float(math.sqrt(cov[1, 1])),
                            float(np.sqrt(np.mean(residual ** 2))), 0.0)
    return _gapped_fit(raws, windows, loads, sigmas, contact, fs, highpass, iterations)


#: Longest contact piece of the gapped fit, in units of the high-pass's ``0.5 / cutoff_hz``
#: (1 s at 0.5 Hz): each piece loses its own line, as the high-pass takes the slow part.
PIECE_UNITS = 1.0
#: Shortest contact piece kept, s (a piece shorter than the margin carries next to nothing
#: once its line is removed).
SHORTEST_PIECE_S = 0.02
#: Seconds per block of the gapped fit's sandwich covariance (its residuals are
#: correlated over the low-pass's span and the pieces').
BLOCK_S = 0.5
#: Relative one-sigma floor of the gapped fit's ratios, times ``(w dt)^2 = dt^2 / b``
#: (``b = mu/kt``; ``1/b`` is about the wheel hop's ``w^2``): the part of the error the
#: residuals do not show, which grows with the sampling's coarseness against the wheel
#: hop. Measured (``docs/guide/calibration.md``): the KRC courses at 500 Hz
#: (``(w dt)^2`` 0.012, 0.1-43 % airborne) up to 0.3 % off at 0.02-0.1 % sigma; a light car
#: on ISO E roads at 200 Hz (0.11, 10-24 % airborne) up to 1.4 % off.
FLOOR_PER_W_DT2 = 0.2


def _gapped_fit(raws: list[np.ndarray], windows: list[slice], loads: list[np.ndarray],
                sigmas: list[float], contact: list[np.ndarray], fs: float,
                highpass: HighPass, iterations: int) -> ReferenceFit:
    """The contact samples' fit of :func:`reference_tyre_ratios`, iterated with its mask.

    Each run of contact samples (cut into pieces of about a second) loses its own
    least-squares line from target and regressors: the integration constants, the double
    integral's drift, and the velocity error the first-order hold makes where ``zu''``
    jumps at take-off and landing (with one spline over the whole drive instead, the light
    car of ``tests/test_reference_liftoff.py`` on ISO E roads at 200 and 500 Hz came out
    0.4-17 % off; with the lines, 0.04-1.4 %).
    """
    low, lags = _low_filter(fs)
    longest = max(round(PIECE_UNITS * 0.5 / highpass.cutoff_hz * fs), 3)
    shortest = max(round(SHORTEST_PIECE_S * fs), 3)
    filtered = [scipy.signal.sosfiltfilt(low, raw, axis=-1)[:, window].T
                for raw, window in zip(raws, windows, strict=True)]

    def solve(keeps: list[np.ndarray]):
        gram, moment, parts = np.zeros((2, 2)), np.zeros(2), []
        for rows, keep, sigma in zip(filtered, keeps, sigmas, strict=True):
            pieces = _pieces(keep, longest, shortest)
            if not pieces:
                continue
            flat, noise = _detrended(rows, pieces, lags)
            gram += flat[:, 1:].T @ flat[:, 1:] - sigma ** 2 * noise * np.eye(2)
            moment += flat[:, 1:].T @ flat[:, 0]
            parts.append((flat, pieces, sigma ** 2 * noise / flat.shape[0]))
        if not parts:
            raise CalibrationError("no stretch of the drives keeps the tyre on the road for "
                                   f"{SHORTEST_PIECE_S:g} s: nothing to fit the tyre on")
        return np.linalg.solve(gram, moment), parts

    for _ in range(iterations):
        coef, parts = solve(contact)
        again = _contact(loads, coef, sigmas, fs)
        if all(np.array_equal(a, b) for a, b in zip(again, contact, strict=True)):
            break
        contact = again
    # Sandwich covariance over blocks of correlated residuals.
    block = max(round(BLOCK_S * fs), 1)
    gram, scores, squares, kept = np.zeros((2, 2)), [], 0.0, 0
    for flat, pieces, _ in parts:
        x, residual = flat[:, 1:], flat[:, 0] - flat[:, 1:] @ coef
        gram += x.T @ x
        ids = np.concatenate([np.arange(lo, hi) for lo, hi in pieces]) // block
        score = np.zeros((int(ids.max()) + 1, 2))
        np.add.at(score, ids, x * residual[:, None])
        scores.append(score[np.any(score != 0, axis=1)])
        squares += float(residual @ residual)
        kept += residual.size
    score = np.concatenate(scores)
    bread = np.linalg.inv(gram)
    cov = bread @ (score.T @ score) @ bread * score.shape[0] / max(score.shape[0] - 2, 1)
    total = sum(keep.size for keep in contact)
    floor = FLOOR_PER_W_DT2 / (fs * fs * abs(float(coef[1])))
    std = np.hypot(np.sqrt(np.diag(cov)), floor * np.abs(coef))
    std = np.maximum(std, _segment_scatter(parts))
    return ReferenceFit(float(coef[0]), float(coef[1]), float(std[0]), float(std[1]),
                        math.sqrt(squares / max(kept, 1)), float(1.0 - kept / total))


#: Groups of contact pieces, in time order, whose separate fits test the stated sigma.
SCATTER_GROUPS = 8


def _segment_scatter(parts: list[tuple[np.ndarray, list[tuple[int, int]], float]]
                     ) -> np.ndarray:
    """The sigma of the whole fit that the scatter of :data:`SCATTER_GROUPS` separate fits
    (contiguous groups of the contact pieces) shows: what the residuals cannot, such as a
    stretch where the tyre model fails; zero with too few pieces."""
    rows = []
    for flat, pieces, noise in parts:
        ends = np.cumsum([hi - lo for lo, hi in pieces])[:-1]
        rows += [(piece, noise) for piece in np.split(flat, ends)]
    if len(rows) < SCATTER_GROUPS:
        return np.zeros(2)
    sizes = np.cumsum([r.shape[0] for r, _ in rows])
    group = np.minimum((SCATTER_GROUPS * (sizes - 1)) // sizes[-1], SCATTER_GROUPS - 1)
    fits = []
    for g in range(SCATTER_GROUPS):
        members = [(r, noise) for (r, noise), k in zip(rows, group, strict=True) if k == g]
        gram = sum((r[:, 1:].T @ r[:, 1:] - noise * r.shape[0] * np.eye(2)
                    for r, noise in members), np.zeros((2, 2)))
        moment = sum((r[:, 1:].T @ r[:, 0] for r, _ in members), np.zeros(2))
        if members and np.all(np.linalg.eigvalsh(gram) > 0):  # a long piece may fill two
            fits.append(np.linalg.solve(gram, moment))
    if len(fits) < SCATTER_GROUPS // 2:
        return np.zeros(2)
    return np.std(np.array(fits), axis=0, ddof=1) / math.sqrt(len(fits))


@dataclass(frozen=True)
class CarRatioBounds(_LogBox):
    """Log-scaled box of the observer's car ratios ``[ks/ms, cs/ms, kt/ms, mu/ms]``, for the
    optimiser plug-ins (which search ``[-1, 1]^4``)."""

    lows: tuple[float, ...]
    highs: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.lows) != 4 or len(self.highs) != 4:
            raise ValueError("CarRatioBounds needs four lows and four highs")
        for name, low, high in zip(RATIO_NAMES, self.lows, self.highs, strict=True):
            _check_range("CarRatioBounds", name, (low, high))

    @classmethod
    def around(cls, car: QuarterCar, span: float = 2.0) -> CarRatioBounds:
        """From ``ratio / span`` to ``ratio * span`` about ``car``'s ratios."""
        ratios = car_ratios(car)
        return cls(tuple((ratios / span).tolist()), tuple((ratios * span).tolist()))

    @property
    def dimension(self) -> int:
        return 4

    @property
    def names(self) -> tuple[str, ...]:
        return RATIO_NAMES

    @property
    def lower(self) -> np.ndarray:
        return np.array(self.lows)

    @property
    def upper(self) -> np.ndarray:
        return np.array(self.highs)

    def _what(self) -> str:
        return "ks/ms, cs/ms, kt/ms, mu/ms"


class ObserverRatioObjective:
    """Batched objective of the observer reference: ratios ``(P, 4)`` -> mean over drives of
    the relative squared error of the high-passed recovered road, ``(P,)``.

    An unstable observer scores ``inf`` (the optimisers treat it as the worst point).
    """

    def __init__(self, drives: tuple[Drive, ...], start_car: QuarterCar, sensors: str,
                 G: float, H: np.ndarray, highpass: HighPass) -> None:
        self.drives, self.start_car, self.sensors = drives, start_car, sensors
        self.G, self.H, self.highpass = float(G), np.asarray(H, dtype=float), highpass
        self.measured, self.truth, self.windows = [], [], []
        for drive in drives:
            channels = [drive.channel(name) for name in sensor_names(sensors)]
            edge = min(round(EDGE_S * drive.fs), drive.n_samples // 4)
            window = slice(edge, drive.n_samples - edge)
            self.measured.append(np.stack(channels))
            self.truth.append(highpass.zero_phase(drive.road, drive.fs)[window])
            self.windows.append(window)

    def one(self, ratios: np.ndarray) -> float:
        car = car_from_ratios(ratios, self.start_car.ms)
        observer = RecoveryObserver(quarter_car_model(car, self.sensors), self.G, self.H)
        if not observer.is_stable:
            return math.inf
        total = 0.0
        for drive, measured, truth, window in zip(self.drives, self.measured, self.truth,
                                                  self.windows, strict=True):
            recovered = self.highpass.zero_phase(observer.recover(measured, drive.fs),
                                                 drive.fs)[window]
            error = recovered - truth
            total += float(error @ error) / float(truth @ truth)
        return total / len(self.drives)

    def __call__(self, ratios: np.ndarray) -> np.ndarray:
        return np.array([self.one(row) for row in np.atleast_2d(ratios)])


@dataclass(frozen=True)
class ObserverReferenceFit:
    """Result of :func:`reference_observer_ratios`.

    Attributes
    ----------
    ratios, ratios_std : numpy.ndarray
        ``[ks/ms, cs/ms, kt/ms, mu/ms]`` and one-sigma uncertainties (from the curvature of
        the objective at the optimum, by finite differences, scaled as a least-squares
        problem's).
    penalty_start, penalty : float
        Relative squared error with the start car and with the calibrated one.
    optimiser : str
        The plug-in used; ``evaluations`` its budget spent.
    """

    ratios: np.ndarray
    ratios_std: np.ndarray
    penalty_start: float
    penalty: float
    optimiser: str
    evaluations: int


def _curvature_std(objective: ObserverRatioObjective, ratios: np.ndarray, n_samples: int,
                   step: float = 0.02) -> np.ndarray:
    """One-sigma of each ratio from the Hessian of the objective in log ratios.

    The objective is a mean squared error ``J``; for a least-squares problem with ``N``
    samples, ``cov ~ 2 J / N * inv(Hessian of J)``.
    """
    log0 = np.log(ratios)
    d = log0.size
    f0 = objective.one(ratios)
    hessian = np.empty((d, d))
    for i in range(d):
        for j in range(i, d):
            values = []
            for si, sj in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                x = log0.copy()
                x[i] += si * step
                x[j] += sj * step
                values.append(objective.one(np.exp(x)))
            hessian[i, j] = hessian[j, i] = (values[0] - values[1] - values[2] + values[3]) \
                / (4 * step * step)
    try:
        cov = 2.0 * f0 / n_samples * np.linalg.inv(hessian)
    except np.linalg.LinAlgError:
        return np.full(d, math.inf)
    return ratios * np.sqrt(np.abs(np.diag(cov)))


def reference_observer_ratios(drives: list[Drive] | tuple[Drive, ...], start_car: QuarterCar,
                              sensors: str, G: float, H: np.ndarray, *,
                              highpass: HighPass | None = None, optimiser: str = "cmaes",
                              budget: int = 400, seed: int = 1, span: float = 2.0
                              ) -> ObserverReferenceFit:
    """The observer's car ratios that best recover surveyed profiles, by an optimiser plug-in.

    Parameters
    ----------
    drives : sequence of Drive
        With profiles; the channels of ``sensors``.
    start_car, sensors, G, H
        The start gain file's observer (its gains are kept).
    optimiser : str
        A name of :data:`optimizers.registry.registry` (``"cmaes"``, ``"nelder-mead"``, ...).
    budget : int
        Objective evaluations.
    span : float
        Ratios searched from ``start / span`` to ``start * span``.

    Raises
    ------
    CalibrationError
        Too short, or no profile.
    """
    from optimizers.base import Problem  # the plug-ins live beside road_env, not in it
    from optimizers.registry import registry

    drives = check_drives(drives, need_both=False, need_speed=False, need_road=True,
                          min_duration=MIN_REFERENCE_DURATION_S)
    highpass = HighPass() if highpass is None else highpass
    objective = ObserverRatioObjective(drives, start_car, sensors, G, H, highpass)
    bounds = CarRatioBounds.around(start_car, span)
    problem = Problem(bounds, objective, name="observer car ratios")
    result = registry.create(optimiser).optimize(problem, budget=budget, seed=seed)
    best = np.asarray(result.gains, dtype=float)
    start_ratios = car_ratios(start_car)
    n_samples = sum(len(t) for t in objective.truth)
    return ObserverReferenceFit(
        ratios=best, ratios_std=_curvature_std(objective, best, n_samples),
        penalty_start=objective.one(start_ratios), penalty=objective.one(best),
        optimiser=optimiser, evaluations=problem.evaluations)
