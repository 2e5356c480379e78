"""The reference tyre fit on drives where the wheel leaves the road often."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

import road_env
from road_env.calibration import Drive, UnreliableCalibration, calibrate, reference_tyre_ratios
from road_env.calibration.blind import wheel_travel
from road_env.calibration.liftoff import spread_mask
from road_env.calibration.reference import _band_filter, _detrended, _low_filter
from road_env.gainfile import GainFile
from road_env.plants import NonlinearQuarterCar
from road_env.vehicle import THESIS_CAR, QuarterCar

#: A light, stiff-tyred car whose wheel leaves a rough road at low speed.
HOPPER = QuarterCar(ms=400.0, mu=60.0, ks=22000.0, cs=1200.0, kt=260000.0)
FS = 500.0


def hopper_drive(road_class: str, speed: float, seed: int = 3, noise: float = 0.05,
                 duration: float = 10.0) -> tuple[Drive, np.ndarray]:
    plant = NonlinearQuarterCar(car=HOPPER, sensors="both")
    spec = road_env.Randomisation(road_classes=(road_class,), speed_range=(speed, speed),
                                  parameter_spread=0.0, noise_std=noise)
    rs = road_env.draw_road_set(np.random.default_rng(seed), 1, duration=duration, fs=FS,
                                sensors="both", randomisation=spec, plant=plant)
    truth = plant.simulate(rs.road[0], FS).airborne
    return Drive(rs.measured[0], FS, "both", speed, rs.road[0], name="rough.csv"), truth


def band_pass_fit(drive: Drive, drop: np.ndarray) -> np.ndarray:
    """The fit as it was before lift-off had its own path: band-passed signals, the
    ``drop`` samples (with 20 ms either side) left out, least squares."""
    sos, _, _ = _band_filter(road_env.HighPass(), drive.fs)
    sprung, unsprung = drive.accelerations
    raw = np.stack([drive.road - wheel_travel(unsprung, drive.fs), sprung, unsprung])
    edge = round(2.0 * drive.fs)
    rows = scipy.signal.sosfiltfilt(sos, raw, axis=-1, padtype=None)[:, edge:-edge]
    keep = ~spread_mask(drop, drive.fs)[edge:-edge]
    return np.linalg.lstsq(rows[1:, keep].T, rows[0, keep], rcond=None)[0]


TRUE = np.array([HOPPER.ms / HOPPER.kt, HOPPER.mu / HOPPER.kt - 1 / (12 * FS * FS)])


def test_heavily_airborne_drive_within_two_sigma():
    drive, truth = hopper_drive("E", 12.0)
    assert 0.15 < truth.mean() < 0.25  # the wheel flies a fifth of the time
    fit = reference_tyre_ratios([drive])
    found, std = np.array([fit.a, fit.b]), np.array([fit.a_std, fit.b_std])
    assert np.all(np.abs(found - TRUE) < 2 * std)
    assert np.all(np.abs(found / TRUE - 1) < 0.01) and np.all(std < 0.01 * TRUE)
    assert truth.mean() < fit.lift_off_share < 0.7  # the flights and their margins
    # The band-pass fit misses even with the true flights left out: its high-pass spreads
    # each flight's error over the contact samples around it.
    old = band_pass_fit(drive, truth)
    assert np.all(np.abs(old - TRUE) > 10 * std) and np.all(old / TRUE - 1 > 0.05)


def test_no_lift_off_keeps_the_band_pass_fit():
    drive, truth = hopper_drive("B", 10.0)
    assert not truth.any()
    fit = reference_tyre_ratios([drive], noise_std=0.0)
    assert fit.lift_off_share == 0.0
    np.testing.assert_allclose([fit.a, fit.b], band_pass_fit(drive, truth), rtol=1e-12)


def test_detrended_noise_power_matches_white_noise():
    sos, lags = _low_filter(FS)
    rng = np.random.default_rng(0)
    noise = scipy.signal.sosfiltfilt(sos, rng.standard_normal((60000, 1)), axis=0)
    pieces = [(start, start + m) for start, m in zip(range(100, 59000, 300),
                                                      [12, 40, 100, 250] * 60, strict=False)]
    flat, expected = _detrended(noise, pieces, lags)
    naive = sum(hi - lo for lo, hi in pieces) * lags[0]
    assert float(flat[:, 0] @ flat[:, 0]) == pytest.approx(expected, rel=0.08)
    assert expected < 0.9 * naive  # each piece's line takes a share of the noise


def test_refused_where_the_wheel_is_almost_always_in_the_air():
    drive, truth = hopper_drive("H", 20.0)
    assert truth.mean() > 0.85
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    with pytest.raises(UnreliableCalibration, match=r"off the road in .* lower speed"):
        calibrate(start, [drive])
    result = calibrate(start, [drive], force=True)
    assert "UNRELIABLE" in result.gain_file.provenance.notes


def test_fit_check_scores_the_road_away_from_the_flights():
    from road_env.calibration.quality import _away_from_flights, fit_problems, reference_error
    from road_env.runtime import StreamingRecoverer

    drive, _ = hopper_drive("E", 12.0)
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    result = calibrate(start, [drive])
    recoverer = StreamingRecoverer(result.gain_file, on_bad="hold")
    rows = np.vstack([recoverer.push(drive.accelerations.T, np.arange(drive.n_samples) / FS),
                      recoverer.finish()])
    truth = result.gain_file.highpass.zero_phase(drive.road, FS)[500:-500]
    every = np.linalg.norm(rows[500:-500, 1] - truth) / np.linalg.norm(truth)
    assert reference_error(result.gain_file, [drive]) < 0.5 * every
    assert fit_problems(result, start, [drive]).problems == ()
    # The margin where it leaves a quarter; the spans alone where not; all where nothing.
    keep, flights = np.ones(1000, dtype=bool), np.zeros(1000, dtype=bool)
    flights[100:110] = True
    assert _away_from_flights(keep, flights, 100.0).sum() == 1000 - 60
    flights[::40] = True
    assert _away_from_flights(keep, flights, 100.0).sum() == 1000 - flights.sum()
    assert _away_from_flights(keep, np.ones(1000, dtype=bool), 100.0).all()
