"""Is a calibration worth writing? Its fit against its start, on the drives it came from.

A calibration can come out worse than the car it started from (a budget of a handful of
evaluations, a profile that is not the drive's road) while its own uncertainties look
small: those measure the curvature of its objective, not whether the answer is right. So
the check is made on what the gain file is for, through the runtime that will run it:

* reference (surveyed profiles): the road recovered by the streaming runtime with the
  calibrated file and with the start file, each against the surveyed profile through the
  same high-pass (zero phase for the linear-phase filter, causal for the causal one); the
  relative RMS error away from the ends where the filter settles, and away from the
  spans the runtime marks airborne (where its lift-off test runs: the road under a flying
  wheel is no car's to fit; on the KRC 4 in course at 5 m/s, 42 % airborne, it took a
  right calibration's error to 0.55-0.60, refused as a poor fit);
* blind: the spectrum check, the recovered road's RMS distance from a power law, calibrated
  against start.

:func:`fit_problems` lists what is wrong, for people; none means the fit may be written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from road_env.calibration.calibrate import Calibration
from road_env.calibration.drives import Drive
from road_env.calibration.liftoff import spread_mask
from road_env.gainfile import GainFile

__all__ = ["MAX_REFERENCE_ERROR", "MAX_SPECTRUM_RESIDUAL_DB", "FitQuality", "fit_problems",
           "reference_error"]

#: Relative RMS error of the recovered road against the surveyed one above which a
#: tyre-force reference fit is poor (a sound fit of the test drives leaves a few per cent).
MAX_REFERENCE_ERROR = 0.5
#: RMS distance (dB) of the recovered road's spectrum from a power law above which a blind
#: fit is poor (a sound fit leaves under 1 dB; the start cars of the tests 2 dB).
MAX_SPECTRUM_RESIDUAL_DB = 6.0
#: How much worse than the start (relative) a fit may come out before it is refused: the
#: two agree to rounding when the start car is already right.
WORSE_TOLERANCE = 0.02
#: Seconds left out at each end of a drive (the high-pass and the filter settling).
SETTLE_S = 1.0
#: Seconds left out either side of a span the runtime marks airborne: its high-pass spreads
#: what the bridge guesses under the flying wheel over about this (KRC courses at 5 m/s,
#: right ratios: 0.02-0.29 outside the spans alone, 0.02-0.10 with this margin, the van's
#: 4 in 2.2 and 0.24; 0.06-0.6 over every sample).
SPAN_MARGIN_S = 0.25


@dataclass(frozen=True)
class FitQuality:
    """The check's numbers: ``start`` and ``calibrated`` (relative error or dB), the
    ``measure`` they are in, and the ``problems`` found."""

    measure: str
    start: float
    calibrated: float
    problems: tuple[str, ...]

    def line(self) -> str:
        """One line for the summary and the provenance."""
        return f"{self.measure}: {self.start:.4g} with the start car, {self.calibrated:.4g} " \
               "calibrated"


def _recovered(gain_file: GainFile, drive: Drive, marked: bool) -> np.ndarray:
    """The runtime's rows ``(time, road[, airborne])`` of ``gain_file`` over ``drive``."""
    from road_env.runtime.recoverer import StreamingRecoverer  # (the runtime's own path)

    columns = [{"sprung_accel": 0, "unsprung_accel": 1}[name] if drive.sensors == "both"
               else 0 for name in gain_file.sensor_columns]
    accel = drive.accelerations
    recoverer = StreamingRecoverer(gain_file, on_bad="hold", airborne_column=marked)
    times = np.arange(accel.shape[1]) / drive.fs
    return np.vstack([recoverer.push(accel[columns].T, times), recoverer.finish()])


def _away_from_flights(keep: np.ndarray, airborne: np.ndarray, fs: float) -> np.ndarray:
    """``keep`` less the airborne spans and :data:`SPAN_MARGIN_S` either side; less the
    spans alone where that leaves under a quarter of ``keep`` (a wheel that flies most of
    the time), and ``keep`` itself where even that leaves nothing."""
    away = keep & ~spread_mask(airborne, fs, SPAN_MARGIN_S)
    if away.sum() >= 0.25 * keep.sum():
        return away
    outside = keep & ~airborne
    return outside if outside.any() else keep


def reference_error(gain_file: GainFile, drives: tuple[Drive, ...] | list[Drive], *,
                    spans_of: GainFile | None = None) -> float:
    """Relative RMS error of the road the runtime recovers with ``gain_file`` from the
    drives against their surveyed profiles (pooled over the drives; inf when the profile
    has nothing left after the high-pass: a flat profile), away from the spans the runtime
    marks airborne with ``spans_of`` (``gain_file`` by default; where its lift-off test
    runs)."""
    from road_env.runtime.airborne import airborne_ratio

    if gain_file.policy is not None:  # the car is what is checked: its static gains
        gain_file = replace(gain_file, policy=None)
    spans_of = gain_file if spans_of is None else replace(spans_of, policy=None)
    error = power = 0.0
    for drive in drives:
        fs = drive.fs
        if drive.sensors != "both" and len(gain_file.sensor_columns) > 1:
            return math.inf  # (the calibration refuses this before)
        marked = drive.sensors == "both" and airborne_ratio(spans_of) is not None
        rows = _recovered(gain_file, drive, marked and spans_of is gain_file)
        if gain_file.filter.mode == "causal":
            truth = gain_file.highpass.causal(drive.road, fs)
        else:
            truth = gain_file.highpass.zero_phase(drive.road, fs)
        index = np.rint(rows[:, 0] * fs).astype(int)
        keep = (index >= SETTLE_S * fs) & (index < drive.n_samples - SETTLE_S * fs)
        if marked:
            flags = rows if spans_of is gain_file else _recovered(spans_of, drive, True)
            airborne = np.zeros(drive.n_samples, dtype=bool)
            airborne[np.rint(flags[:, 0] * fs).astype(int)] = flags[:, 2] > 0
            keep = _away_from_flights(keep, airborne[index], fs)
        if not keep.any():
            continue
        error += float(np.sum((rows[keep, 1] - truth[index[keep]]) ** 2))
        power += float(np.sum(truth[index[keep]] ** 2))
    if not power > 0:
        return math.inf
    return math.sqrt(error / power)


def fit_problems(calibration: Calibration, start: GainFile,
                 drives: tuple[Drive, ...] | list[Drive]) -> FitQuality:
    """What is wrong with ``calibration`` of ``start``'s car from ``drives``: worse than
    the start, a poor fit, or a car that is not finite."""
    problems = []
    car = calibration.gain_file.car
    values = [car.ms, car.mu, car.ks, car.cs, car.kt]
    if not all(math.isfinite(v) and v > 0 for v in values):
        problems.append(f"the calibrated car is not physical ({car.as_dict()})")
    unknown = [name for name, (value, std) in calibration.parameters.items()
               if not (math.isfinite(value) and math.isfinite(std))]
    if unknown:
        problems.append(f"{', '.join(unknown)}: no finite value and uncertainty (the data do "
                        "not constrain them)")
    if calibration.kind == "reference":
        measure = "relative RMS error of the recovered road against the surveyed profile"
        # Both away from the calibrated file's airborne spans (its mu/ms is the better).
        before = reference_error(_structure_of(start, calibration.gain_file), drives,
                                 spans_of=calibration.gain_file)
        after = reference_error(calibration.gain_file, drives) if not problems else math.inf
        # An observer's recovery error depends on its gains as much as on the car (the body
        # sensor alone leaves 0.2 at its best, more at low rates): its absolute level says
        # nothing of the car, and the identification's own residual judges whether the
        # profile is the drive's (road_env.calibration.reliability). The tyre-force
        # recovery depends on the car's ratios alone.
        limit = MAX_REFERENCE_ERROR if calibration.method == "tyre-force" else math.inf
    else:
        measure = "spectrum check (RMS dB of the recovered road from a power law)"
        spectrum = calibration.spectrum
        before, after = ((spectrum.residual_db_start, spectrum.residual_db)
                         if spectrum is not None else (math.nan, math.nan))
        limit = MAX_SPECTRUM_RESIDUAL_DB
    if not math.isfinite(after):
        problems.append(f"{measure} cannot be computed ({after!r}): the data do not constrain "
                        "the car (a flat or wrong profile?)")
    elif after > before * (1 + WORSE_TOLERANCE) + 1e-12:
        problems.append(f"worse than the start: {measure} {after:.4g} calibrated, {before:.4g} "
                        "with the start car")
    elif after > limit:
        flying = calibration.extra.get("tyre lift-off dropped")
        problems.append(f"a poor fit: {measure} {after:.4g}, above {limit:g} (is the profile "
                        "that of this drive?" + (f" Or the wheel in the air: {flying} left "
                                                 "out of the tyre fit" if flying else "")
                        + ")" if calibration.kind == "reference" else
                        f"a poor fit: {measure} {after:.4g} dB, above {limit:g} dB")
    return FitQuality(measure, before, after, tuple(problems))


def _structure_of(start: GainFile, calibrated: GainFile) -> GainFile:
    """The start car in the calibrated file's structure (an observer's start for a
    tyre-force result is compared as a tyre-force file of the start car)."""
    if start.method == calibrated.method:
        return start
    if calibrated.method == "tyre-force":
        return GainFile.create_tyre_force(
            start.car, start.sample_rate_hz, highpass=start.highpass,
            mode=start.filter.mode, latency_samples=start.filter.latency_samples)
    return start
