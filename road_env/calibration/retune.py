"""Re-tune an observer's gains for a calibrated car.

Gains tuned for one car are not the best for another (the thesis car's gains on a car with
three times its spring leave most of the error). Once the car is identified, its gains are
re-tuned by a bounded search: Nelder-Mead in log gains from the start file's, minimising
the recovery's error over drives simulated with the identified plant (its nonlinear
extras included) and the observer running the identified linear car:

* randomised drives as the comparison draws them (ISO 8608 classes A-D, 5-30 m/s), about
  the identified car with a small spread, at the accelerometer noise measured on the data;
* the surveyed sections themselves, driven by the identified plant at the drive's speed
  and at 0.7 and 1.4 times it (real roads are not one power law).

:func:`retune_switched_kalman` tunes the switched fixed-lag smoother (the identified
damper asymmetry carried, :mod:`road_env.switched`) on the same drives: its road corner and
level by Nelder-Mead in log units, the noise at the measured level and a fixed lag.
:func:`validation_error` scores a gain file through the streaming runtime on the surveyed
drives themselves, the measured accelerations: the calibration's own validation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.optimize
import scipy.signal

from road_env.calibration.drives import Drive
from road_env.observer import RecoveryObserver
from road_env.scenarios import Randomisation, RoadSet, draw_road_set
from road_env.statespace import quarter_car_model
from road_env.vehicle import QuarterCar

__all__ = ["BandPenalty", "GainRetune", "KalmanRetune", "retune_gains",
           "retune_switched_kalman", "tuning_sets", "validation_error"]

#: The gain box of the search (the comparison's): G in 1/s, H per sensor.
G_RANGE, H_RANGE = (0.01, 1e4), (0.01, 1e5)
#: Band of the tuning score, Hz.
SCORE_BAND_HZ = (1.0, 20.0)
#: Seconds not scored at each end of a tuning drive (the observer's and filters' start).
SKIP_S = 2.0
#: Speeds of the surveyed sections' extra drives, as multiples of the drive's own.
SECTION_SPEEDS = (0.7, 1.0, 1.4)


@dataclass(frozen=True)
class GainRetune:
    """What :func:`retune_gains` found.

    Attributes
    ----------
    G, H : float, tuple of float
        The re-tuned gains.
    start_penalty, penalty : float
        The penalty on the tuning drives with the start gains and with these.
    evaluations : int
        Penalty evaluations spent.
    description : str
        The search and its drives, for the provenance.
    """

    G: float
    H: tuple[float, ...]
    start_penalty: float
    penalty: float
    evaluations: int
    description: str


def _section_set(drive: Drive, plant, sensors: str, factor: float, noise: float,
                 rng: np.random.Generator) -> RoadSet | None:
    """The drive's surveyed road driven at ``factor`` times its speed by ``plant``."""
    fs, n = drive.fs, drive.n_samples
    road = drive.road - drive.road[0]
    m = int(n / factor)
    if m < round(8.0 * fs):
        return None
    # Position along the section in samples of the original: sample j at factor * j.
    elevation = np.interp(factor * np.arange(m), np.arange(n), road)
    accel = plant.measure(elevation, fs)
    accel = accel + noise * rng.standard_normal(accel.shape)
    speed = (drive.speed or 10.0) * factor
    return RoadSet(fs=fs, sensors=sensors, road=elevation[None], measured=accel[None],
                   speeds=np.array([speed]), classes=("surveyed",), cars=(plant.car,),
                   plants=(plant,))


def tuning_sets(plant, sensors: str, fs: float, drives: tuple[Drive, ...], noise_std: float,
                n_roads: int, duration: float, spread: float, seed: int) -> list[RoadSet]:
    """The tuning drives of :func:`retune_gains`: ``n_roads`` randomised drives of
    ``plant`` (spread ``spread``), then each surveyed section at :data:`SECTION_SPEEDS`."""
    rng = np.random.default_rng(seed)
    spec = Randomisation(parameter_spread=spread, noise_std=float(noise_std))
    plant = replace(plant, sensors=sensors)
    sets = [draw_road_set(rng, n_roads, duration=duration, fs=fs, sensors=sensors,
                          randomisation=spec, plant=plant)]
    for drive in drives:
        if drive.road is None:
            continue
        for factor in SECTION_SPEEDS:
            section = _section_set(drive, plant, sensors, factor, noise_std, rng)
            if section is not None:
                sets.append(section)
    return sets


class BandPenalty:
    """Mean over drives of the relative squared error of the recovered road in
    :data:`SCORE_BAND_HZ`, after the high-pass, for observer gains on one car.

    Each candidate's observer, a single-input system from ``H r`` to the road
    (:meth:`RecoveryObserver.simulator`), runs as second-order sections of its
    first-order-hold discretisation (``sosfilt``; the same to about 1e-9) and the error
    through one zero-phase band filter: a few milliseconds a drive.
    """

    def __init__(self, sets: list[RoadSet], car: QuarterCar, highpass) -> None:
        fs = sets[0].fs
        self.fs, self.car = fs, car
        self.model = quarter_car_model(car, sets[0].sensors)
        band = scipy.signal.butter(4, list(SCORE_BAND_HZ), "bandpass", fs=fs, output="sos")
        self.sos = np.concatenate([highpass.sos(fs), band])
        self.measured, self.truth, self.windows, self.power = [], [], [], []
        for road_set in sets:
            skip = round(SKIP_S * fs)
            window = slice(skip, road_set.n_samples - skip)
            truth = scipy.signal.sosfiltfilt(self.sos, road_set.road, axis=-1)[:, window]
            self.measured.append(road_set.measured)
            self.truth.append(truth)
            self.windows.append(window)
            self.power.append(np.sum(truth ** 2, axis=-1))
        self.n_drives = sum(t.shape[0] for t in self.truth)

    def __call__(self, G: float, H: np.ndarray) -> float:
        observer = RecoveryObserver(self.model, G, H)
        if not observer.is_stable:
            return math.inf
        a, _, c, _ = observer.matrices
        b = np.zeros((a.shape[0], 1))
        b[-1] = 1.0
        ad, bd, cd, dd, _ = scipy.signal.cont2discrete((a, b, c, np.zeros((1, 1))),
                                                       1.0 / self.fs, method="foh")
        z, p, k = scipy.signal.ss2zpk(ad, bd, cd, dd)
        sections = scipy.signal.zpk2sos(z, p, k)
        total = 0.0
        for measured, truth, window, power in zip(self.measured, self.truth, self.windows,
                                                  self.power, strict=True):
            recovered = scipy.signal.sosfilt(sections, observer.combine(measured), axis=-1)
            band = scipy.signal.sosfiltfilt(self.sos, recovered, axis=-1)[:, window]
            errors = np.sum((band - truth) ** 2, axis=-1) / power
            total += float(np.sum(errors))
        value = total / self.n_drives
        return value if math.isfinite(value) else math.inf


def retune_gains(car: QuarterCar, plant, sensors: str, G: float, H, fs: float, *,
                 highpass, drives: tuple[Drive, ...] = (), noise_std: float = 0.02,
                 budget: int = 150, n_roads: int = 12, duration: float = 20.0,
                 spread: float = 0.05, seed: int = 0) -> GainRetune:
    """Re-tune observer gains ``(G, H)`` for ``car`` by Nelder-Mead on simulated drives.

    Parameters
    ----------
    car : QuarterCar
        The observer's model (the identified linear car).
    plant : road_env.plants.Plant
        The identified plant that drives the tuning roads (``sensors`` its channels).
    sensors : str
        The observer's accelerometers.
    G, H
        The start gains (the search starts there; the result is never worse on the
        tuning drives).
    fs : float
        Sample rate, Hz.
    highpass : HighPass
        The gain file's high-pass (the penalty's).
    drives : tuple of Drive
        Drives with surveyed profiles: their roads join the tuning drives.
    noise_std : float
        Accelerometer noise of the simulated drives, m/s^2.
    budget : int
        Penalty evaluations of the search.
    n_roads, duration, spread, seed
        The randomised drives: how many, how long (s), the car's spread about ``plant``
        and the seed.
    """
    sets = tuning_sets(plant, sensors, fs, drives, noise_std, n_roads, duration, spread, seed)
    spec = Randomisation(parameter_spread=spread, noise_std=float(noise_std))
    penalty = BandPenalty(sets, car, highpass)
    lows = np.log([G_RANGE[0]] + [H_RANGE[0]] * len(np.ravel(H)))
    highs = np.log([G_RANGE[1]] + [H_RANGE[1]] * len(np.ravel(H)))
    evaluations = 0

    def objective(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        inside = np.clip(x, lows, highs)
        g, h = math.exp(inside[0]), np.exp(inside[1:])
        value = penalty(g, h)
        return min(value, 1e6) * (1.0 + float(np.sum((x - inside) ** 2)))  # the box's wall

    x0 = np.log(np.concatenate([[float(G)], np.ravel(H).astype(float)]))
    x0 = np.clip(x0, lows, highs)
    start_penalty = objective(x0)
    simplex = np.vstack([x0] + [x0 + 0.7 * np.eye(x0.size)[k] for k in range(x0.size)])
    result = scipy.optimize.minimize(objective, x0, method="Nelder-Mead",
                                     options={"maxfev": max(budget - 1, x0.size + 1),
                                              "initial_simplex": simplex,
                                              "xatol": 1e-3, "fatol": 1e-6})
    best = np.clip(result.x, lows, highs)
    penalty = objective(best)
    if not penalty < start_penalty:
        best, penalty = x0, start_penalty
    classes = "".join(spec.road_classes)
    description = (f"gains re-tuned for the calibrated car: Nelder-Mead in log gains from the "
                   f"start's G {float(G):.4g}, H {np.ravel(H).tolist()}, {evaluations} "
                   f"evaluations of the relative squared error in "
                   f"{SCORE_BAND_HZ[0]:g}-{SCORE_BAND_HZ[1]:g} Hz on {n_roads} drives of "
                   f"{duration:g} s simulated with the identified plant (ISO {classes}, "
                   f"{spec.speed_range[0]:g}-{spec.speed_range[1]:g} m/s, spread "
                   f"{spread:g}, noise {noise_std:.3g} m/s^2, seed {seed})"
                   + (f" and {len(sets) - 1} drives of the surveyed section(s) at "
                      f"{', '.join(f'{f:g}' for f in SECTION_SPEEDS)} x their speed"
                      if len(sets) > 1 else "")
                   + f"; penalty {start_penalty:.4g} -> {penalty:.4g}")
    return GainRetune(G=float(math.exp(best[0])), H=tuple(np.exp(best[1:]).tolist()),
                      start_penalty=float(start_penalty), penalty=float(penalty),
                      evaluations=evaluations, description=description)


@dataclass(frozen=True)
class KalmanRetune:
    """What :func:`retune_switched_kalman` found.

    Attributes
    ----------
    parameters : numpy.ndarray
        ``[corner_hz, level, noise_std, lag_s]`` of the smoother.
    rebound_compression : float
        The damper asymmetry it carries.
    start_penalty, penalty : float
        The penalty on the tuning drives at the start parameters and at these.
    evaluations : int
        Penalty evaluations spent.
    description : str
        The search, for the provenance.
    """

    parameters: np.ndarray
    rebound_compression: float
    start_penalty: float
    penalty: float
    evaluations: int
    description: str


def _band_scores(sets: list[RoadSet], highpass) -> tuple[np.ndarray, list]:
    """The score filter (high-pass, then :data:`SCORE_BAND_HZ`) and each set's filtered
    truth, window and power."""
    fs = sets[0].fs
    band = scipy.signal.butter(4, list(SCORE_BAND_HZ), "bandpass", fs=fs, output="sos")
    sos = np.concatenate([highpass.sos(fs), band])
    out = []
    for road_set in sets:
        skip = round(SKIP_S * fs)
        window = slice(skip, road_set.n_samples - skip)
        truth = scipy.signal.sosfiltfilt(sos, road_set.road, axis=-1)[:, window]
        out.append((road_set.measured, truth, window, np.sum(truth ** 2, axis=-1)))
    return sos, out


def retune_switched_kalman(car: QuarterCar, plant, sensors: str, rebound_compression: float,
                           fs: float, *, highpass, drives: tuple[Drive, ...] = (),
                           noise_std: float = 0.02, lag_s: float = 1.0, budget: int = 40,
                           n_roads: int = 12, duration: float = 20.0, spread: float = 0.05,
                           seed: int = 0) -> KalmanRetune:
    """Tune the switched fixed-lag smoother of ``car`` and ``rebound_compression``.

    The drives are :func:`retune_gains`' (the same seed gives the same drives); the search
    is Nelder-Mead over ``log(corner_hz), log(level)`` from 1 Hz and ``level = 0.01
    noise_std^2`` (only ``level / noise_std^2`` shapes the gains), ``budget`` evaluations of
    the relative squared error in :data:`SCORE_BAND_HZ`; ``noise_std`` and ``lag_s`` fixed.
    """
    from road_env.fixed_lag import FixedLagSmoother

    sets = tuning_sets(plant, sensors, fs, drives, noise_std, n_roads, duration, spread, seed)
    sos, scored = _band_scores(sets, highpass)
    n_drives = sum(t.shape[0] for _, t, _, _ in scored)
    noise = float(noise_std)
    evaluations = 0

    def objective(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        corner, level = (math.exp(v) for v in np.clip(x, -30.0, 30.0))
        if not corner < 0.25 * fs:
            return 1e6
        try:
            smoother = FixedLagSmoother(car, sensors, fs, corner, level, noise, lag_s,
                                        rebound_compression=rebound_compression)
        except ValueError:
            return 1e6
        total = 0.0
        for measured, truth, window, power in scored:
            recovered = smoother.smooth(measured)
            band = scipy.signal.sosfiltfilt(sos, recovered, axis=-1)[:, window]
            total += float(np.sum(np.sum((band - truth) ** 2, axis=-1) / power))
        value = total / n_drives
        return min(value, 1e6) if math.isfinite(value) else 1e6

    x0 = np.log([1.0, 0.01 * noise * noise])
    start_penalty = objective(x0)
    simplex = np.vstack([x0, x0 + np.array([0.7, 0.0]), x0 + np.array([0.0, 1.5])])
    result = scipy.optimize.minimize(objective, x0, method="Nelder-Mead",
                                     options={"maxfev": max(budget - 1, 3),
                                              "initial_simplex": simplex,
                                              "xatol": 1e-3, "fatol": 1e-6})
    best, penalty = (result.x, float(result.fun)) if result.fun < start_penalty else (
        x0, start_penalty)
    corner, level = (float(math.exp(v)) for v in best)
    parameters = np.array([corner, level, noise, float(lag_s)])
    description = (f"switched fixed-lag smoother tuned for the calibrated car with its damper "
                   f"asymmetry (rebound/compression {rebound_compression:.4g}): Nelder-Mead "
                   f"in log(corner_hz, level) from 1 Hz, {0.01 * noise * noise:.3g} m^2/s, "
                   f"{evaluations} evaluations on the gains' tuning drives (seed {seed}); "
                   f"noise_std {noise:.3g} m/s^2 (measured), lag {lag_s:g} s; penalty "
                   f"{start_penalty:.4g} -> {penalty:.4g}")
    return KalmanRetune(parameters=parameters, rebound_compression=float(rebound_compression),
                        start_penalty=float(start_penalty), penalty=penalty,
                        evaluations=evaluations, description=description)


def validation_error(gain_file, drives: tuple[Drive, ...]) -> float:
    """Mean relative RMS error in :data:`SCORE_BAND_HZ` of ``gain_file`` run by the
    streaming runtime on the measured accelerations of the drives with surveyed profiles
    (the truth high-passed by the file's high-pass, zero-phase; :data:`SKIP_S` left out at
    each end); NaN without such drives."""
    from road_env.runtime import StreamingRecoverer

    fs = gain_file.sample_rate_hz
    band = scipy.signal.butter(4, list(SCORE_BAND_HZ), "bandpass", fs=fs, output="sos")
    errors = []
    for drive in drives:
        if drive.road is None:
            continue
        accel = np.column_stack([drive.channel(name) for name in gain_file.sensor_columns])
        recoverer = StreamingRecoverer(gain_file)
        t = np.arange(accel.shape[0]) / fs
        rows = np.concatenate([recoverer.push(accel, t), recoverer.finish()])
        skip = round(SKIP_S * fs)
        window = slice(skip, accel.shape[0] - skip)
        truth = scipy.signal.sosfiltfilt(band, gain_file.highpass.zero_phase(
            drive.road - drive.road[0], fs))[window]
        recovered = scipy.signal.sosfiltfilt(band, rows[:, 1])[window]
        errors.append(math.sqrt(float(np.sum((recovered - truth) ** 2) / np.sum(truth ** 2))))
    return float(np.mean(errors)) if errors else math.nan
