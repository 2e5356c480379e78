"""Output-error identification of the car from a surveyed section.

The candidate car is driven with the surveyed profile (the road under the tyre, time-sampled
at the drive's speed) and its accelerations are fitted to the measured ones, channel by
channel, in the band where the accelerometers see the road (:data:`BAND_HZ`, zero-phase
band-pass of both). This identifies the car itself, whatever gains the recovery will run:
the sprung channel alone carries four independent coefficients of the road-to-body transfer
function, which fix ``ks/ms``, ``cs/ms``, ``kt/ms`` and ``mu/ms`` (no acceleration shows the
scale ``ms``).

In stages, each :func:`scipy.optimize.least_squares` on log parameters, each step bounded
within a factor :data:`MAX_STEP_FACTOR` of where it starts:

1. the linear quarter car, simulated exactly (the first-order hold of
   :func:`road_env.scenarios.measure`, as second-order sections), from the start car, and
   from scaled starts where that leaves much of the signal unexplained (a car 10-200 % off
   nominal can sit beyond a local minimum of the start's basin);
2. the nonlinear quarter car (:class:`road_env.plants.NonlinearQuarterCar`, compiled RK4):
   the same four ratios plus the damper's rebound/compression ratio, the progressive
   spring's cubic coefficient and tyre lift-off at the static load;
3. where more misfit is left than the noise explains, a bump stop (gap and rate) too.

An extra the data does not pin down (its one-sigma above :data:`IDENTIFIED_STD`, or not two
sigma from its linear value) is fixed at its linear value (ratio 1, no cubic term, no bump
stop) and the fit repeated; the nonlinear car is kept only where it fits better than the
linear one. Samples found airborne from both accelerometers
(:mod:`road_env.calibration.liftoff`) are left out of the fit.

Uncertainty: the Gauss-Newton covariance in the sandwich form over blocks of
:data:`BLOCK_S` seconds, ``inv(J'J) (sum_b J_b' r_b r_b' J_b) inv(J'J)`` (band-passed
residuals are correlated over a block, and hold model error besides noise; the block form
scales the covariance by what the residuals actually are). Where extras were left out, the
four ratios' uncertainty also holds how far leaving them out moved them, and is never below
the full fit's. Which parameters the data identifies: each one's relative one-sigma, their
correlation matrix and the singular values of the Jacobian in log parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal

from road_env.calibration.drives import (
    MIN_REFERENCE_DURATION_S,
    CalibrationError,
    Drive,
    check_drives,
)
from road_env.calibration.liftoff import airborne_mask, spread_mask
from road_env.calibration.reference import reference_tyre_ratios
from road_env.calibration.spectra import accelerometer_noise_std
from road_env.plants.linear import LinearQuarterCar
from road_env.plants.nonlinear_quarter_car import NonlinearQuarterCar
from road_env.statespace import quarter_car_model, sensor_names
from road_env.vehicle import QuarterCar

__all__ = ["BAND_HZ", "CarIdentification", "identify_car", "linear_accelerations", "ratio_plant"]

#: Band of the fit, Hz: above the 0.5 Hz the high-pass keeps, below most accelerometer noise.
BAND_HZ = (0.5, 20.0)
#: Seconds left out of the fit at the start (the drive's initial state is unknown: the
#: candidate starts from rest) and at the end (the zero-phase band-pass's edge).
START_S, END_S = 3.0, 1.0
#: Block length of the covariance's sandwich, s: longer than the band's correlation time.
BLOCK_S = 2.0
#: A parameter counts as identified when its one-sigma (in log units: relative) is below this.
IDENTIFIED_STD = 0.25
#: Unit of the cubic coefficient in the fit, 1/m^2 (a progression travel of 0.1 m).
CUBIC_UNIT = 100.0
#: Names of the linear car's parameters, then of the nonlinear extras.
LINEAR_NAMES = ("ks/ms", "cs/ms", "kt/ms", "mu/ms")
EXTRA_NAMES = ("rebound/compression", "cubic (1/m^2)", "bump-stop gap (m)",
               "bump-stop rate (x ks)")
#: Index of the cubic coefficient (the one parameter fitted on a linear scale: it can be 0).
CUBIC = 5
#: The extras' values that make the car linear (no bump stop: an infinite gap).
LINEAR_EXTRAS = (1.0, 0.0, math.inf, 10.0)
#: Misfit (residual power over the noise's) above which a bump stop is tried.
BUMP_MISFIT = 1.5
#: Relative residual of the linear fit above which the scaled starts are tried too.
RESTART_RESIDUAL = 0.2
#: A fit moves each parameter by at most this factor from where it starts.
MAX_STEP_FACTOR = 20.0
#: Residual evaluations of the quick look from each scaled start.
RESTART_NFEV = 8
#: Scaled starts of the linear stage (factors on ks/ms, kt/ms), besides the start car.
STARTS = ((1.0, 1.0), (2.5, 1.0), (0.5, 1.0), (1.0, 1.6), (1.0, 0.6), (2.5, 1.6), (2.5, 0.6))


def ratio_plant(values: np.ndarray, sensors: str, nonlinear: bool, ms: float = 1.0):
    """The plant of parameter values ``[ks/ms, cs/ms, kt/ms, mu/ms(, r, q, gap, rate)]``.

    ``r`` is the damper's rebound/compression ratio (the mean of the two rates is ``cs``),
    ``q`` the cubic coefficient of the spring in 1/m^2 (``F = ks d (1 + q d^2)``), ``gap``
    the bump stop's compression (m; ``inf`` for none) and ``rate`` its rate over ``ks``;
    the nonlinear plant lifts its tyre off at the static load.
    """
    ks, cs, kt, mu = (float(v) * ms for v in values[:4])
    car = QuarterCar(ms=float(ms), mu=mu, ks=ks, cs=cs, kt=kt)
    if not nonlinear:
        return LinearQuarterCar(car, sensors)
    r, q, gap, rate = (float(v) for v in values[4:8])
    return NonlinearQuarterCar(car=car, sensors=sensors, rebound_factor=2.0 * r / (1.0 + r),
                               compression_factor=2.0 / (1.0 + r),
                               progression_travel=1.0 / math.sqrt(q) if q > 0 else math.inf,
                               bump_stop_gap=gap, bump_stop_rate=rate)


def linear_accelerations(ratios: np.ndarray, road: np.ndarray, fs: float) -> np.ndarray:
    """``zs''``, ``zu''`` ``(2, n)`` of the linear car of ``ratios`` over ``road`` (from rest
    at ``road[0] = 0``), exact for a road linear between samples.

    The first-order-hold discretisation of :func:`road_env.scenarios.measure` (the same
    to about 1e-9 of the peak), run as second-order sections: one ``sosfilt`` per channel,
    some six times faster than the block recursion for the one-off systems of a fit,
    whose matrices change at every candidate.
    """
    car = QuarterCar(ms=1.0, mu=float(ratios[3]), ks=float(ratios[0]), cs=float(ratios[1]),
                     kt=float(ratios[2]))
    model = quarter_car_model(car, "both")
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete((model.A, model.B, model.C, model.D),
                                                   1.0 / fs, method="foh")
    out = np.empty((2, road.shape[-1]))
    for row in range(2):
        z, p, k = scipy.signal.ss2zpk(ad, bd, cd[row:row + 1], dd[row:row + 1])
        out[row] = scipy.signal.sosfilt(scipy.signal.zpk2sos(z, p, k), road)
    return out


@dataclass(frozen=True)
class CarIdentification:
    """What :func:`identify_car` found.

    Attributes
    ----------
    names : tuple of str
        Parameter names: :data:`LINEAR_NAMES`, then those of :data:`EXTRA_NAMES` fitted.
    values, stds : numpy.ndarray
        Values and one-sigma uncertainties (delta method from log parameters).
    identified : numpy.ndarray of bool
        Whether the data pins each one down (relative one-sigma below
        :data:`IDENTIFIED_STD`; the cubic coefficient: one-sigma below that share of
        :data:`CUBIC_UNIT`).
    correlation : numpy.ndarray
        Correlation matrix of the estimates.
    singular_values : numpy.ndarray
        Of the Jacobian in log parameters, over the largest (a small one: a combination
        the data does not see).
    extras : numpy.ndarray
        The nonlinear extras in use, ``[r, q, gap, rate]`` (:func:`ratio_plant`); those not
        identified at their linear values (:data:`LINEAR_EXTRAS`).
    misfit : float
        Residual power over what the accelerometer noise alone would leave in the band
        (about 1: the car explains the data to the noise).
    relative_residual : float
        RMS of the band-passed residual over the RMS of the band-passed measurement.
    noise_std : tuple of float
        Accelerometer noise estimated per channel of the first drive, m/s^2.
    airborne_share : float
        Share of the fitted samples where the fitted car's tyre is off the road.
    measured_airborne_share : float or None
        Share of the samples found airborne from both accelerometers
        (:func:`road_env.calibration.liftoff.airborne_mask`, at the ``mu/ms`` of
        :func:`_mask_ratio`, the threshold's noise from the sprung channel) and left out of
        the fit; None when no drive has both.
    sensors : str
        The channels fitted.
    evaluations : int
        Simulations of the car spent.
    """

    names: tuple[str, ...]
    values: np.ndarray
    stds: np.ndarray
    identified: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    extras: np.ndarray
    misfit: float
    relative_residual: float
    noise_std: tuple[float, ...]
    airborne_share: float
    measured_airborne_share: float | None
    sensors: str
    evaluations: int

    @property
    def ratios(self) -> np.ndarray:
        """``[ks/ms, cs/ms, kt/ms, mu/ms]``."""
        return np.asarray(self.values[:4], dtype=float)

    @property
    def ratio_stds(self) -> np.ndarray:
        return np.asarray(self.stds[:4], dtype=float)

    @property
    def rebound_compression(self) -> float:
        return float(self.extras[0])

    @property
    def cubic(self) -> float:
        return float(self.extras[1])

    @property
    def is_nonlinear(self) -> bool:
        return not np.array_equal(self.extras, np.array(LINEAR_EXTRAS))

    def car(self, ms: float) -> QuarterCar:
        """The identified linear car with sprung mass ``ms``."""
        ks, cs, kt, mu = (float(v) * ms for v in self.ratios)
        return QuarterCar(ms=float(ms), mu=mu, ks=ks, cs=cs, kt=kt)

    def plant(self, ms: float, sensors: str):
        """The identified plant (nonlinear when an extra was identified, with lift-off)."""
        return ratio_plant(np.concatenate([self.ratios, self.extras]), sensors, True, ms)

    def parameters(self) -> dict[str, tuple[float, float]]:
        """Name to ``(value, one-sigma)``."""
        return {name: (float(v), float(s))
                for name, v, s in zip(self.names, self.values, self.stds, strict=True)}

    def describe(self) -> str:
        """One line: which parameters the data identifies, and the fit's quality."""
        parts = [f"{name} {'identified' if ok else 'NOT identified'}"
                 for name, ok in zip(self.names, self.identified, strict=True)]
        worst = np.max(np.abs(self.correlation - np.eye(len(self.names))))
        return (f"output error over {BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz ({self.sensors}): "
                f"{', '.join(parts)}; largest correlation {worst:.2f}, smallest singular "
                f"value {self.singular_values[-1]:.2g} of the largest; residual "
                f"{100 * self.relative_residual:.3g} % of the signal, {self.misfit:.3g} x "
                f"the noise's")


class _Problem:
    """Residuals of one parameterisation over the drives' band-passed channels."""

    def __init__(self, drives: tuple[Drive, ...], channels: tuple[str, ...],
                 mu_per_ms: float) -> None:
        self.drives, self.channels = drives, channels
        fs = drives[0].fs
        self.fs = fs
        self.sos = scipy.signal.butter(4, [BAND_HZ[0], min(BAND_HZ[1], 0.4 * fs)], "bandpass",
                                       fs=fs, output="sos")
        self.roads, self.targets, self.windows, self.weights, self.blocks = [], [], [], [], []
        self.noise: list[float] = []
        self.scales: list[np.ndarray] = []
        airborne, measured_samples = 0, 0
        block, start = round(BLOCK_S * fs), 0
        for drive in drives:
            n = drive.n_samples
            window = slice(min(round(START_S * fs), n // 3), n - min(round(END_S * fs), n // 6))
            measured = np.stack([drive.channel(name) for name in channels])
            band = scipy.signal.sosfiltfilt(self.sos, measured, axis=-1)[:, window]
            scale = np.sqrt(np.mean(band ** 2, axis=-1))
            if np.any(scale <= 0):
                raise CalibrationError(f"{drive.name}: a channel is flat in "
                                       f"{BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz")
            self.roads.append(drive.road - drive.road[0])  # the car rests on the road's start
            self.targets.append(band)
            self.windows.append(window)
            noise = [accelerometer_noise_std(row, fs) for row in measured]
            keep = np.ones(window.stop - window.start)
            if drive.sensors == "both":
                # Tyre lift-off, found from both accelerometers, is left out of the fit.
                # The sprung channel's noise: the unsprung channel's estimate is an upper
                # bound (the wheel still carries road near Nyquist).
                flags = airborne_mask(drive.accelerations, mu_per_ms,
                                      noise_std=noise[channels.index("sprung_accel")]
                                      if "sprung_accel" in channels else
                                      accelerometer_noise_std(drive.channel("sprung_accel"),
                                                              fs))[window]
                airborne += int(flags.sum())
                measured_samples += flags.size
                keep[spread_mask(flags, fs)] = 0.0
            # Channels weighted alike; drives per sample.
            self.weights.append(keep[None, :] / scale[:, None])
            self.scales.append(scale)
            m = window.stop - window.start
            ids = start + np.arange(m) // block
            start = int(ids[-1]) + 1
            self.blocks.append(np.tile(ids, len(channels)))
            self.noise.extend(noise)
        self.block_ids = np.concatenate(self.blocks)
        self.kept = np.concatenate([np.broadcast_to(w > 0, w.shape).reshape(-1)
                                    for w in self.weights])
        self.measured_airborne = airborne / measured_samples if measured_samples else None
        self.evaluations = 0

    def simulate(self, values: np.ndarray, nonlinear: bool, drive: int) -> np.ndarray:
        rows = [("sprung_accel", "unsprung_accel").index(name) for name in self.channels]
        if not nonlinear:
            return linear_accelerations(values, self.roads[drive], self.fs)[rows]
        accel = ratio_plant(values, "both", True).measure(self.roads[drive], self.fs)
        return accel[rows]

    def residuals(self, values: np.ndarray, nonlinear: bool) -> np.ndarray:
        self.evaluations += 1
        out = []
        for k in range(len(self.drives)):
            try:
                sim = self.simulate(values, nonlinear, k)
            except (ValueError, RuntimeError):  # a candidate outside what a car can be
                return np.full(self.block_ids.size, 1e3)
            band = scipy.signal.sosfiltfilt(self.sos, sim, axis=-1)[:, self.windows[k]]
            out.append(((band - self.targets[k]) * self.weights[k]).reshape(-1))
        r = np.concatenate(out)
        return np.where(np.isfinite(r), r, 1e3)

    def expected_noise_power(self) -> float:
        """Mean square of the weighted residual that the noise alone would leave."""
        freqs = np.fft.rfftfreq(1 << 15, 1.0 / self.fs)[1:]
        _, response = scipy.signal.sosfreqz(self.sos, worN=freqs, fs=self.fs)
        share = float(np.mean(np.abs(response) ** 4))  # forward and backward
        total, count = 0.0, 0
        noise = iter(self.noise)
        for scales in self.scales:
            for scale in scales:
                total += (next(noise) / scale) ** 2 * share
                count += 1
        return total / count


def _vector(values: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Fit coordinates of the free parameters: logs, the cubic coefficient linear."""
    with np.errstate(divide="ignore"):
        x = np.log(np.where(values > 0, values, 1.0))
    x[CUBIC] = values[CUBIC] / CUBIC_UNIT
    return x[free]


def _values(x: np.ndarray, base: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Parameter values of fit coordinates ``x`` (the others from ``base``)."""
    values = base.astype(float).copy()
    logs = np.exp(np.clip(x, -50.0, 50.0))
    where = np.flatnonzero(free)
    values[where] = logs
    if free[CUBIC]:
        values[CUBIC] = max(float(x[int(np.sum(free[:CUBIC]))]), 0.0) * CUBIC_UNIT
    return values


def _fit(problem: _Problem, base: np.ndarray, free: np.ndarray, nonlinear: bool,
         max_nfev: int = 30):
    """Least squares from ``base`` over the ``free`` parameters, each kept within a factor
    :data:`MAX_STEP_FACTOR` of its start (the cubic coefficient within 0-50 units): a step
    into cars no simulation can run would leave a flat, meaningless residual."""
    x0 = _vector(base, free)
    span = math.log(MAX_STEP_FACTOR)
    lower, upper = x0 - span, x0 + span
    if free[CUBIC]:
        k = int(np.sum(free[:CUBIC]))
        lower[k], upper[k] = 0.0, 50.0
        x0[k] = min(max(x0[k], 0.0), 50.0)

    def fun(x):
        return problem.residuals(_values(x, base, free), nonlinear)

    return scipy.optimize.least_squares(fun, x0, bounds=(lower, upper), method="trf",
                                        diff_step=1e-4, x_scale=1.0, max_nfev=max_nfev,
                                        ftol=1e-6, xtol=1e-6)


def _covariance(jac: np.ndarray, residual: np.ndarray, block_ids: np.ndarray) -> np.ndarray:
    """Sandwich covariance of the parameters over blocks of correlated residuals."""
    p = jac.shape[1]
    bread = np.linalg.pinv(jac.T @ jac)
    scores = np.zeros((int(block_ids.max()) + 1, p))
    np.add.at(scores, block_ids, jac * residual[:, None])
    n_blocks = int(np.count_nonzero(np.any(scores != 0, axis=1)))
    meat = scores.T @ scores * n_blocks / max(n_blocks - p, 1)
    return bread @ meat @ bread


def identify_car(drives: list[Drive] | tuple[Drive, ...], start: QuarterCar, *,
                 channels: tuple[str, ...] | None = None, nonlinear: bool = True
                 ) -> CarIdentification:
    """Identify the car's ratios by output error against surveyed profiles.

    Parameters
    ----------
    drives : sequence of Drive
        With profiles (``Drive.road``) on their time base.
    start : QuarterCar
        Where the search starts (the start gain file's car).
    channels : tuple of str, optional
        The accelerometer channels to fit (default: every channel the first drive has;
        every drive needs them).
    nonlinear : bool
        Also fit the damper's asymmetry, the cubic spring and tyre lift-off (stage 2).

    Raises
    ------
    CalibrationError
        Too short, no profile, a missing channel, or a flat channel.
    """
    drives = check_drives(drives, need_both=False, need_speed=False, need_road=True,
                          min_duration=MIN_REFERENCE_DURATION_S)
    if channels is None:
        channels = sensor_names(drives[0].sensors)
    for drive in drives:
        for name in channels:
            drive.channel(name)  # CalibrationError naming the drive when absent
    sensors = {("sprung_accel",): "sprung", ("unsprung_accel",): "unsprung"}.get(
        tuple(channels), "both")
    problem = _Problem(tuple(drives), tuple(channels), _mask_ratio(drives, start))
    ratios0 = np.array([start.ks, start.cs, start.kt, start.mu]) / start.ms

    # Stage 1: the linear car from the start; from scaled starts too when that fit leaves
    # much of the signal unexplained (a car far off can sit beyond another minimum).
    free = np.zeros(8, dtype=bool)
    free[:4] = True
    best_base = np.concatenate([ratios0, LINEAR_EXTRAS])
    best = _fit(problem, best_base, free, nonlinear=False)
    if math.sqrt(2.0 * best.cost / problem.kept.sum()) > RESTART_RESIDUAL:
        # A few steps from each scaled start; the full fit only from one that does better
        # (a nonlinear car leaves a large linear residual in every basin).
        for ks_factor, kt_factor in STARTS[1:]:
            base = np.concatenate([ratios0 * np.array([ks_factor, 1.0, kt_factor, 1.0]),
                                   LINEAR_EXTRAS])
            quick = _fit(problem, base, free, nonlinear=False, max_nfev=RESTART_NFEV)
            if quick.cost < 0.8 * best.cost:
                base = _values(quick.x, base, free)
                fit = _fit(problem, base, free, nonlinear=False)
                if fit.cost < best.cost:
                    best, best_base = fit, base
    fit, values, nonlinear_fit = best, _values(best.x, best_base, free), False
    full_values = full_std_x = full_free = None

    if nonlinear:
        # Stage 2: asymmetry and cubic spring (from a mild cubic: 0 is on its bound).
        base = values.copy()
        base[4:6] = (1.0, 0.2 * CUBIC_UNIT)
        trial_free = free.copy()
        trial_free[4:6] = True
        trial = _fit(problem, base, trial_free, nonlinear=True)
        trial_values = _values(trial.x, base, trial_free)
        # Stage 3: a bump stop, where a misfit beyond the noise is left (from a gap the
        # fitted car's compression reaches).
        noise_power = problem.expected_noise_power()
        if np.mean(trial.fun[problem.kept] ** 2) > BUMP_MISFIT * noise_power:
            bump_base = trial_values.copy()
            bump_base[6:8] = (0.8 * _max_compression(problem, trial_values), 10.0)
            bump_free = trial_free.copy()
            bump_free[6:8] = True
            bump = _fit(problem, bump_base, bump_free, nonlinear=True)
            if bump.cost < 0.9 * trial.cost:
                trial, trial_values, trial_free = \
                    bump, _values(bump.x, bump_base, bump_free), bump_free
        # Keep the extras the data pins down; refit with the others at their linear values.
        std_x = _stds(trial, problem, trial_free)
        full_values, full_std_x, full_free = trial_values, std_x, trial_free
        keep = trial_free.copy()
        x_of = dict(zip(np.flatnonzero(trial_free), trial.x, strict=True))
        for k in range(4, 8):
            if not trial_free[k]:
                continue
            significant = (x_of[k] > 2 * std_x[k]) if k == CUBIC else \
                (abs(x_of[k]) > 2 * std_x[k] if k == 4 else True)
            keep[k] = std_x[k] < IDENTIFIED_STD and significant
        if not keep[6] or not keep[7]:
            keep[6:8] = False
        if keep[4:].any() and trial.cost < fit.cost:  # the nonlinear car nests the linear
            base = trial_values.copy()
            base[4:][~keep[4:]] = np.array(LINEAR_EXTRAS)[~keep[4:]]
            if not np.array_equal(keep, trial_free):
                trial = _fit(problem, base, keep, nonlinear=True)
            fit, free, nonlinear_fit = trial, keep, True
            values = _values(trial.x, base, keep)

    std_x = _stds(fit, problem, free)
    if full_values is not None and not np.array_equal(free, full_free):
        # Extras left out move the four ratios (a cubic spring's stiffening goes into ks):
        # their uncertainty holds that choice too, never below the full fit's.
        shift = np.abs(np.log(values[:4] / full_values[:4]))
        std_x[:4] = np.maximum(full_std_x[:4], np.hypot(std_x[:4], shift))
    cov = _covariance(fit.jac, fit.fun, problem.block_ids)
    where = np.flatnonzero(free)
    names = tuple((LINEAR_NAMES + EXTRA_NAMES)[k] for k in where)
    shown = values[where]
    stds = np.array([std_x[k] * (CUBIC_UNIT if k == CUBIC else values[k]) for k in where])
    identified = np.array([std_x[k] < IDENTIFIED_STD for k in where])
    outer = np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
    correlation = np.divide(cov, outer, out=np.eye(cov.shape[0]), where=outer > 0)
    singular = np.linalg.svd(fit.jac, compute_uv=False)
    singular = singular / singular[0] if singular[0] > 0 else singular

    residual_power = float(np.mean(fit.fun[problem.kept] ** 2))
    misfit = residual_power / max(problem.expected_noise_power(), 1e-300)
    airborne = 0.0
    if nonlinear_fit:
        plant = ratio_plant(values, "both", True)
        flags = np.concatenate([plant.simulate(road, problem.fs).airborne[window]
                                for road, window in zip(problem.roads, problem.windows,
                                                        strict=True)])
        airborne = float(flags.mean())
    return CarIdentification(
        names=names, values=shown, stds=stds, identified=identified,
        correlation=correlation, singular_values=singular, extras=values[4:8].copy(),
        misfit=misfit, relative_residual=math.sqrt(residual_power),
        noise_std=tuple(problem.noise[:len(channels)]), airborne_share=airborne,
        measured_airborne_share=problem.measured_airborne, sensors=sensors,
        evaluations=problem.evaluations)


def _mask_ratio(drives: tuple[Drive, ...], start: QuarterCar) -> float:
    """``mu/ms`` for the lift-off mask: the reference tyre fit's where every drive has both
    accelerometers (linear least squares, its own mask iterated; within 1.2 % of the true
    ratio on a drive 11 % airborne at 200 Hz, where the start car's finds 1.25 % of the
    samples airborne and that fit's 11.25 %), else the start car's."""
    if all(drive.sensors == "both" for drive in drives):
        try:
            fit = reference_tyre_ratios(drives)
        except CalibrationError:
            pass
        else:
            fs = drives[0].fs
            ratio = (fit.b + 1.0 / (12.0 * fs * fs)) / fit.a  # the car's mu, not the recovery's
            if math.isfinite(ratio) and ratio > 0:
                return float(ratio)
    return start.mu / start.ms


def _stds(fit, problem: _Problem, free: np.ndarray) -> np.ndarray:
    """One-sigma of each parameter's fit coordinate, ``(8,)`` (inf where not free)."""
    out = np.full(8, np.inf)
    cov = _covariance(fit.jac, fit.fun, problem.block_ids)
    std = np.sqrt(np.abs(np.diag(cov)))
    # A parameter the residual does not move at all is not identified (not exact).
    seen = np.sum(fit.jac ** 2, axis=0) > 0
    out[np.flatnonzero(free)] = np.where(seen & (std > 0), std, np.inf)
    return out


def _max_compression(problem: _Problem, values: np.ndarray) -> float:
    """Largest suspension compression of the car of ``values`` over the drives, m."""
    plant = ratio_plant(values, "both", True)
    reach = 0.0
    for road in problem.roads:
        states = plant.simulate(road, problem.fs).states
        reach = max(reach, float(np.max(states[1] - states[0])))
    return max(reach, 1e-3)
