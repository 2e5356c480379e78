"""Calibration: known answers on cars with known ratios, the refusals, the gain file."""

from __future__ import annotations

import numpy as np
import pytest

import road_env
from road_env.calibration import (
    CalibrationError,
    CarRatioBounds,
    Drive,
    calibrate,
    car_ratios,
    fit_suspension_ratios,
    fit_tyre_ratios,
    reference_observer_ratios,
    reference_tyre_ratios,
)
from road_env.gainfile import GainFile, read_gain_file, write_gain_file
from road_env.runtime import StreamingRecoverer
from road_env.vehicle import THESIS_CAR, QuarterCar

#: A car 12-30 % off the thesis car: what the calibration must find.
CAR = QuarterCar(ms=560.0, mu=38.0, ks=15500.0, cs=1900.0, kt=182000.0)
START_RATIOS = (THESIS_CAR.ms / THESIS_CAR.kt, THESIS_CAR.mu / THESIS_CAR.kt)


def one_drive(car: QuarterCar = CAR, road_class: str = "C", speed: float = 20.0,
              fs: float = 500.0, duration: float = 30.0, noise: float = 0.02, seed: int = 3,
              plant=None) -> road_env.RoadSet:
    spec = road_env.Randomisation(road_classes=(road_class,), speed_range=(speed, speed),
                                  parameter_spread=0.0, noise_std=noise)
    return road_env.draw_road_set(np.random.default_rng(seed), 1, duration=duration, fs=fs,
                                  car=car, randomisation=spec, plant=plant)


def as_drive(rs: road_env.RoadSet, *, road: bool = False, speed: bool = True,
             name: str = "drive") -> Drive:
    return Drive(rs.measured[0], rs.fs, rs.sensors, float(rs.speeds[0]) if speed else None,
                 rs.road[0] if road else None, name=name)


@pytest.fixture(scope="module")
def noisy_drives() -> list[road_env.RoadSet]:
    return [one_drive(seed=3), one_drive(road_class="B", speed=14.0, seed=4)]


@pytest.mark.parametrize("k", [0, 1])
def test_blind_tyre_ratios_within_their_stated_uncertainty(noisy_drives, k):
    fit = fit_tyre_ratios([as_drive(noisy_drives[k])], START_RATIOS)
    a, b = CAR.ms / CAR.kt, CAR.mu / CAR.kt - 1 / (12 * 500.0 ** 2)
    # The start is 10-30 % off; the estimate within 3 sigma, and sigma under 1 %.
    assert abs(fit.a - a) < 3 * fit.a_std and fit.a_std < 0.01 * a
    assert abs(fit.b - b) < 3 * fit.b_std and fit.b_std < 0.01 * b
    assert fit.residual_db < 0.3 * fit.residual_db_start
    assert fit.noise_std[0] == pytest.approx(0.02, rel=0.1)
    assert fit.waviness[0] == pytest.approx(2.0, abs=0.05)


def test_blind_joint_fit_of_two_drives(noisy_drives):
    fit = fit_tyre_ratios([as_drive(rs, name=f"d{i}") for i, rs in enumerate(noisy_drives)],
                          START_RATIOS)
    assert len(fit.waviness) == 2
    assert abs(fit.a / (CAR.ms / CAR.kt) - 1) < 3 * fit.a_std / fit.a


def test_suspension_ratios_exact_on_noise_free_linear_data():
    rs = one_drive(noise=0.0, fs=1000.0, duration=12.0)
    fit = fit_suspension_ratios([as_drive(rs)])
    assert fit.ks_per_ms == pytest.approx(CAR.ks / CAR.ms, rel=1e-3)
    assert fit.cs_per_ms == pytest.approx(CAR.cs / CAR.ms, rel=1e-3)
    assert fit.explained > 0.999999


def test_reference_tyre_ratios_exact_on_noise_free_linear_data():
    fs = 1000.0
    rs = one_drive(noise=0.0, fs=fs, duration=12.0)
    fit = reference_tyre_ratios([as_drive(rs, road=True)], noise_std=0.0)
    # Exact up to the O(dt^2) of first-order-hold data: 3e-4 at 1 kHz; b is the
    # recovery's (its double integration runs dt^2/12 zu'' ahead).
    assert fit.a == pytest.approx(CAR.ms / CAR.kt, rel=3e-4)
    assert fit.b == pytest.approx(CAR.mu / CAR.kt - 1 / (12 * fs * fs), rel=3e-4)
    road = road_env.TyreForceRecovery((fit.a, fit.b), leak=0.0).recover(rs.measured[0], fs)
    hp = road_env.HighPass()
    error = (hp.zero_phase(road, fs) - hp.zero_phase(rs.road[0], fs))[3000:-3000]
    assert np.sqrt(np.mean(error ** 2)) < 1e-3 * np.std(rs.road[0])


def test_refusals_name_the_problem():
    rs = one_drive(duration=6.0)
    with pytest.raises(CalibrationError, match="too short"):
        fit_tyre_ratios([as_drive(rs)], START_RATIOS)
    long = one_drive(duration=12.0)
    with pytest.raises(CalibrationError, match="no speed"):
        fit_tyre_ratios([as_drive(long, speed=False)], START_RATIOS)
    sprung = Drive(long.measured[0, :1], long.fs, "sprung", 20.0, name="phone.csv")
    with pytest.raises(CalibrationError, match=r"phone\.csv: one sensor .* where two are needed"):
        fit_tyre_ratios([sprung], START_RATIOS)
    smooth = one_drive(road_class="A", speed=5.0, noise=2.0, duration=12.0)
    with pytest.raises(CalibrationError, match="too smooth"):
        fit_tyre_ratios([as_drive(smooth)], START_RATIOS)
    with pytest.raises(CalibrationError, match="no surveyed profile"):
        reference_tyre_ratios([as_drive(long)])


def test_calibrate_writes_a_runnable_gain_file_with_provenance(tmp_path, noisy_drives):
    start = GainFile.create_tyre_force(THESIS_CAR, 500.0)
    result = calibrate(start, [as_drive(noisy_drives[0], name="drive-c.csv")])
    gain_file = result.gain_file
    assert (result.kind, result.method, gain_file.method) == ("blind", "tyre-force",
                                                               "tyre-force")
    assert gain_file.car.ms == THESIS_CAR.ms  # the scale no accelerometer sees
    assert gain_file.car.ms / gain_file.car.kt == pytest.approx(CAR.ms / CAR.kt, rel=0.02)
    assert gain_file.car.mu / gain_file.car.kt == pytest.approx(CAR.mu / CAR.kt, rel=0.02)
    notes = gain_file.provenance.notes
    assert "blind" in notes and "drive-c.csv" in notes and "+-" in notes
    path = tmp_path / "cal.json"
    write_gain_file(path, gain_file)
    again = read_gain_file(path)
    assert again.tyre_force.ratios == gain_file.tyre_force.ratios
    rows = StreamingRecoverer(again).push(noisy_drives[0].measured[0].T[:1000])
    assert np.all(np.isfinite(rows))


def test_calibrated_observer_car_from_blind_ratios(noisy_drives):
    start = GainFile.create(THESIS_CAR, "both", 1.0, [3.0, 30.0], 500.0)
    result = calibrate(start, [as_drive(noisy_drives[0])])
    assert result.gain_file.method == "observer"
    assert (result.gain_file.G, result.gain_file.H) == (start.G, start.H)
    found, true = car_ratios(result.gain_file.car), car_ratios(CAR)
    for name, k in (("kt/ms", 2), ("mu/ms", 3), ("ks/ms", 0), ("cs/ms", 1)):
        value, std = result.parameters[name]
        assert value == pytest.approx(found[k])
        assert abs(value - true[k]) < 4 * std + 1e-9, name
    with pytest.raises(CalibrationError, match="gains"):
        calibrate(GainFile.create_tyre_force(THESIS_CAR, 500.0), [as_drive(noisy_drives[0])],
                  method="observer")


def test_observer_reference_calibration_by_an_optimiser_plugin():
    fs = 200.0
    car = QuarterCar(ms=500.0, mu=45.0, ks=21000.0, cs=1300.0, kt=165000.0)
    rs = one_drive(car=car, fs=fs, duration=10.0, noise=0.0)
    drive = as_drive(rs, road=True)
    fit = reference_observer_ratios([drive], THESIS_CAR, "both", 1.0, [3.0, 30.0],
                                    optimiser="nelder-mead", budget=60, seed=0)
    assert fit.evaluations == 60
    assert fit.penalty < 0.5 * fit.penalty_start
    assert np.all(np.isfinite(fit.ratios_std)) and np.all(fit.ratios_std > 0)
    bounds = CarRatioBounds.around(THESIS_CAR)
    assert bounds.contains(fit.ratios)


def test_short_reference_drive_keeps_the_start_suspension():
    rs = one_drive(noise=0.0, fs=500.0, duration=9.0)
    start = GainFile.create_tyre_force(THESIS_CAR, 500.0)
    result = calibrate(start, [as_drive(rs, road=True)])
    assert result.kind == "reference" and "ks/ms" not in result.parameters
    assert (result.gain_file.car.ks, result.gain_file.car.cs) == (THESIS_CAR.ks, THESIS_CAR.cs)
    assert "too short" in result.extra["suspension"]
    assert result.gain_file.tyre_force.a == pytest.approx(CAR.ms / CAR.kt, rel=2e-3)


def test_blind_uncertainty_matches_the_spread_over_independent_drives():
    # Twelve drives of one car with known ratios (30 s at 200 Hz, 0.05 m/s^2 of noise): the
    # stated one-sigma (curvature scaled by the residuals) is neither overconfident nor
    # uninformative against the spread of the estimates. Measured: stated 0.79 % and
    # 0.63 %, RMS errors 0.39 % and 0.46 % (ms/kt, mu/kt); a jackknife over five 6 s
    # segments stated 6.9 % and 5.8 %: the segments' spectra are coarser than the drive's.
    fs = 200.0
    a, b = CAR.ms / CAR.kt, CAR.mu / CAR.kt - 1 / (12 * fs * fs)
    fits = [fit_tyre_ratios([as_drive(one_drive(fs=fs, noise=0.05, seed=seed))], START_RATIOS)
            for seed in range(12)]
    errors = np.array([(f.a / a - 1, f.b / b - 1) for f in fits])
    stated = np.array([(f.a_std / f.a, f.b_std / f.b) for f in fits]).mean(axis=0)
    spread = np.sqrt(np.mean(errors ** 2, axis=0))
    assert np.all(stated > 0.8 * spread) and np.all(stated < 4.0 * spread)
    assert np.all(np.abs(errors) < 3 * stated)
