"""Calibration data: drives of one car, and the refusals when they cannot support an answer.

A :class:`Drive` is what a calibration sees of one drive: the accelerometer channels at one
sample rate, the speed, and (for a reference calibration) the surveyed road under the tyre
on the same time base. Every check that refuses data raises :class:`CalibrationError`
naming the drive and the problem, before any estimate is made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from road_env.statespace import SENSOR_SETS, sensor_names

__all__ = ["MIN_BLIND_DURATION_S", "MIN_REFERENCE_DURATION_S", "CalibrationError", "Drive",
           "check_drives"]

#: Shortest total drive time a blind calibration accepts, s: the body mode near 1 Hz and the
#: 0.6 Hz low edge of the fitted band need tens of cycles to show in a spectrum.
MIN_BLIND_DURATION_S = 10.0
#: Shortest total drive time a reference calibration accepts, s (the 0.5 Hz high-pass of the
#: comparison needs a few seconds to settle at each end, which are not used).
MIN_REFERENCE_DURATION_S = 8.0


class CalibrationError(ValueError):
    """The data cannot support a calibration (too short, too smooth, a sensor or the speed
    missing, ...); the message names the drive and the problem."""


@dataclass(frozen=True)
class Drive:
    """One drive of the car to calibrate.

    Parameters
    ----------
    accelerations : numpy.ndarray
        ``(n_sensors, n_samples)`` in m/s^2, channels in the order of
        :func:`road_env.sensor_names` of ``sensors``.
    fs : float
        Sample rate in Hz.
    sensors : {"sprung", "unsprung", "both"}
        Which accelerometers ``accelerations`` holds.
    speed : float or None
        Mean speed in m/s (the road prior is stated in space, so a blind calibration needs
        it); None when unknown.
    road : numpy.ndarray or None
        Surveyed road elevation under the tyre, m, ``(n_samples,)`` on the same time base
        (reference calibration); None for a blind one.
    name : str
        Where the drive came from (a file name), for messages and provenance.
    """

    accelerations: np.ndarray
    fs: float
    sensors: str = "both"
    speed: float | None = None
    road: np.ndarray | None = None
    name: str = "drive"

    def __post_init__(self) -> None:
        if self.sensors not in SENSOR_SETS:
            raise ValueError(f"{self.name}: unknown sensor set {self.sensors!r}; choose one "
                             f"of {list(SENSOR_SETS)}")
        accel = np.asarray(self.accelerations, dtype=float)
        n_sensors = len(sensor_names(self.sensors))
        if accel.ndim == 1 and n_sensors == 1:
            accel = accel[None, :]
        if accel.ndim != 2 or accel.shape[0] != n_sensors:
            raise ValueError(f"{self.name}: accelerations must have shape ({n_sensors}, "
                             f"n_samples) for sensor set {self.sensors!r}, got {accel.shape}")
        if not np.all(np.isfinite(accel)):
            raise CalibrationError(f"{self.name}: accelerations hold NaN or infinite values")
        fs = float(self.fs)
        if not (math.isfinite(fs) and fs > 0):
            raise ValueError(f"{self.name}: sample rate must be positive and finite, got "
                             f"{self.fs!r}")
        object.__setattr__(self, "accelerations", accel)
        object.__setattr__(self, "fs", fs)
        if self.speed is not None:
            speed = float(self.speed)
            if not (math.isfinite(speed) and speed > 0):
                raise CalibrationError(f"{self.name}: speed must be positive and finite (m/s), "
                                       f"got {self.speed!r}")
            object.__setattr__(self, "speed", speed)
        if self.road is not None:
            road = np.asarray(self.road, dtype=float).reshape(-1)
            if road.shape[0] != accel.shape[1]:
                raise CalibrationError(f"{self.name}: the profile has {road.shape[0]} samples, "
                                       f"the accelerations {accel.shape[1]}")
            if not np.all(np.isfinite(road)):
                raise CalibrationError(f"{self.name}: the profile holds NaN or infinite values")
            object.__setattr__(self, "road", road)

    @property
    def n_samples(self) -> int:
        return self.accelerations.shape[1]

    @property
    def duration(self) -> float:
        """Seconds covered by the samples."""
        return self.n_samples / self.fs

    def channel(self, name: str) -> np.ndarray:
        """One accelerometer channel by column name (``"sprung_accel"``, ...)."""
        names = sensor_names(self.sensors)
        if name not in names:
            raise CalibrationError(f"{self.name}: no {name} channel (sensor set "
                                   f"{self.sensors!r})")
        return self.accelerations[names.index(name)]


def check_drives(drives: list[Drive] | tuple[Drive, ...], *, need_both: bool,
                 need_speed: bool, need_road: bool, min_duration: float) -> tuple[Drive, ...]:
    """The drives, if they can support the calibration asked for, else CalibrationError.

    Parameters
    ----------
    drives : sequence of Drive
        At least one, all at one sample rate.
    need_both : bool
        Both accelerometers are needed (the tyre force, the suspension transfer).
    need_speed : bool
        The speed is needed (the blind road prior is stated in space).
    need_road : bool
        A surveyed profile is needed (reference calibration).
    min_duration : float
        Shortest total duration, s.
    """
    drives = tuple(drives)
    if not drives:
        raise CalibrationError("no drives to calibrate from")
    for drive in drives:
        if not isinstance(drive, Drive):
            raise TypeError(f"expected road_env.calibration.Drive, got {type(drive).__name__}")
    rates = {drive.fs for drive in drives}
    if len(rates) > 1:
        raise CalibrationError(f"drives at different sample rates {sorted(rates)} Hz; "
                               f"calibrate drives of one rate together")
    for drive in drives:
        if need_both and drive.sensors != "both":
            raise CalibrationError(
                f"{drive.name}: one sensor ({drive.sensors}) where two are needed: this "
                f"calibration measures the tyre force or the suspension from both the sprung "
                f"and the unsprung accelerometer")
        if need_speed and drive.speed is None:
            raise CalibrationError(
                f"{drive.name}: no speed: the blind road prior (ISO 8608 power law in space) "
                f"needs the speed to fix the band it holds in (give a speed column or --speed)")
        if need_road and drive.road is None:
            raise CalibrationError(f"{drive.name}: no surveyed profile for a reference "
                                   f"calibration")
    total = sum(drive.duration for drive in drives)
    if total < min_duration:
        raise CalibrationError(f"too short: {total:.3g} s of driving, at least "
                               f"{min_duration:g} s are needed")
    return drives
