"""Output-error identification and the gains' re-tuning: known cars, known answers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

import road_env
from road_env.calibration import Drive, calibrate
from road_env.calibration.identify import identify_car, linear_accelerations
from road_env.calibration.retune import BandPenalty, retune_gains
from road_env.filters import HighPass
from road_env.gainfile import GainFile
from road_env.observer import RecoveryObserver
from road_env.plants import NonlinearQuarterCar
from road_env.scenarios import measure
from road_env.statespace import quarter_car_model
from road_env.vehicle import THESIS_CAR, QuarterCar

#: A car with three times the thesis car's spring, as the issue's real car.
STIFF = QuarterCar(ms=430.0, mu=56.0, ks=55000.0, cs=1800.0, kt=138000.0)


def drive_of(plant, *, fs=200.0, duration=12.0, noise=0.0, seed=2, road_class="C",
             speed=15.0, sensors="sprung") -> tuple[Drive, road_env.RoadSet]:
    spec = road_env.Randomisation(road_classes=(road_class,), speed_range=(speed, speed),
                                  parameter_spread=0.0, noise_std=noise)
    rs = road_env.draw_road_set(np.random.default_rng(seed), 1, duration=duration, fs=fs,
                                sensors="both", randomisation=spec, plant=plant)
    accel = rs.measured[0][:1] if sensors == "sprung" else rs.measured[0]
    return Drive(accel, fs, sensors, speed, rs.road[0], name="section"), rs


def test_linear_accelerations_match_the_exact_simulation():
    road = np.cumsum(np.random.default_rng(0).standard_normal(3000)) * 1e-4
    road -= road[0]
    ratios = np.array([128.0, 4.2, 320.0, 0.13])
    car = QuarterCar(ms=1.0, mu=0.13, ks=128.0, cs=4.2, kt=320.0)
    exact = measure(car, "both", road, 500.0)
    fast = linear_accelerations(ratios, road, 500.0)
    assert np.max(np.abs(fast - exact)) < 1e-7 * np.max(np.abs(exact))


def test_sprung_sensor_alone_identifies_a_linear_car_exactly():
    from road_env.plants import LinearQuarterCar

    drive, _ = drive_of(LinearQuarterCar(STIFF, "both"), duration=10.0)
    found = identify_car([drive], THESIS_CAR, nonlinear=False)
    true = np.array([STIFF.ks, STIFF.cs, STIFF.kt, STIFF.mu]) / STIFF.ms
    assert found.names == ("ks/ms", "cs/ms", "kt/ms", "mu/ms")
    np.testing.assert_allclose(found.ratios, true, rtol=1e-4)
    assert found.identified.all() and found.relative_residual < 1e-4
    assert found.car(STIFF.ms).ks == pytest.approx(STIFF.ks, rel=1e-4)


@pytest.mark.slow
def test_nonlinear_car_with_noise_identified_within_its_uncertainty():
    plant = NonlinearQuarterCar(car=STIFF, sensors="both")
    drive, _ = drive_of(plant, duration=16.0, noise=0.05, road_class="C", seed=4)
    found = identify_car([drive], THESIS_CAR)
    true = {"ks/ms": STIFF.ks / STIFF.ms, "cs/ms": STIFF.cs / STIFF.ms,
            "kt/ms": STIFF.kt / STIFF.ms, "mu/ms": STIFF.mu / STIFF.ms,
            "rebound/compression": 3.0, "cubic (1/m^2)": 100.0, "bump-stop gap (m)": 0.06,
            "bump-stop rate (x ks)": 10.0}
    assert "rebound/compression" in found.names  # the damper's asymmetry, identified
    for name, (value, std) in found.parameters().items():
        assert abs(value - true[name]) < 3 * std, name
        assert std > 0
    assert 0.5 < found.misfit < 2.0  # explained to the noise
    assert "identified" in found.describe()
    assert np.allclose(np.diag(found.correlation), 1.0)


def test_identification_refuses_a_drive_without_a_profile():
    drive, _ = drive_of(NonlinearQuarterCar(car=STIFF), duration=10.0)
    with pytest.raises(road_env.calibration.CalibrationError, match="surveyed profile"):
        identify_car([Drive(drive.accelerations, drive.fs, "sprung", 15.0)], THESIS_CAR)


def test_band_penalty_equals_the_observer_recovery_band_passed():
    rs = road_env.draw_road_set(np.random.default_rng(0), 2, duration=8.0, fs=200.0,
                                sensors="sprung")
    penalty = BandPenalty([rs], THESIS_CAR, HighPass())
    observer = RecoveryObserver(quarter_car_model(THESIS_CAR, "sprung"), 300.0, [1300.0])
    recovered = observer.recover(rs.measured, rs.fs)
    band = scipy.signal.sosfiltfilt(penalty.sos, recovered, axis=-1)[:, penalty.windows[0]]
    truth = penalty.truth[0]
    expected = np.mean(np.sum((band - truth) ** 2, axis=-1) / np.sum(truth ** 2, axis=-1))
    assert penalty(300.0, [1300.0]) == pytest.approx(expected, rel=1e-4)
    assert penalty(300.0, [-1300.0]) == np.inf  # unstable


def test_retuned_gains_beat_the_start_gains_on_the_identified_car():
    plant = NonlinearQuarterCar(car=STIFF, sensors="sprung")
    tuned = retune_gains(STIFF, plant, "sprung", 347.0, [1287.0], 200.0,
                         highpass=HighPass(), noise_std=0.05, budget=30, n_roads=3,
                         duration=10.0)
    assert tuned.penalty < 0.9 * tuned.start_penalty
    assert tuned.evaluations <= 31 and "Nelder-Mead" in tuned.description
    # Started at the optimum it stays there: never worse than the start.
    again = retune_gains(STIFF, plant, "sprung", tuned.G, tuned.H, 200.0,
                         highpass=HighPass(), noise_std=0.05, budget=8, n_roads=3,
                         duration=10.0)
    assert again.penalty <= again.start_penalty


@pytest.mark.slow
def test_reference_calibration_of_a_body_sensor_file_identifies_and_retunes():
    plant = NonlinearQuarterCar(car=STIFF, sensors="both")
    drive, _ = drive_of(plant, duration=12.0, noise=0.05)
    start = GainFile.create(THESIS_CAR, "sprung", 347.0, [1287.0], 200.0)
    # The observer's re-tuning (the switched smoother, which this car's 3:1 damper would
    # bring in, is tests/test_switched.py's).
    result = calibrate(start, [drive], retune_budget=20, switched_budget=0)
    car = result.gain_file.car
    assert result.kind == "reference" and result.gain_file.method == "observer"
    assert car.ms == THESIS_CAR.ms
    assert car.ks / car.ms == pytest.approx(STIFF.ks / STIFF.ms, rel=0.02)
    assert car.kt / car.ms == pytest.approx(STIFF.kt / STIFF.ms, rel=0.02)
    assert (result.gain_file.G, result.gain_file.H) != (start.G, start.H)
    notes = result.gain_file.provenance.notes
    assert "output-error" in notes and "re-tuned" in notes and "identified" in notes
    kept = calibrate(start, [drive], retune_budget=0)
    assert (kept.gain_file.G, kept.gain_file.H) == (start.G, start.H)


@pytest.mark.slow
def test_identification_uncertainty_covers_the_truth_on_random_cars():
    """The issue's criterion: >= 90 % of identified parameters within 2 sigma."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from eval_identification import random_car, truth

    rng = np.random.default_rng(11)
    inside = total = 0
    for _ in range(5):
        plant = NonlinearQuarterCar(car=random_car(rng), sensors="both")
        drive, _ = drive_of(plant, fs=250.0, duration=20.0, noise=0.05,
                            road_class=str(rng.choice(["B", "C", "D"])),
                            speed=float(rng.uniform(8.0, 30.0)), seed=int(rng.integers(1000)))
        found = identify_car([drive], THESIS_CAR)
        true = truth(plant)
        for name, value, std, ok in zip(found.names, found.values, found.stds,
                                        found.identified, strict=True):
            if ok:
                total += 1
                inside += abs(value - true[name]) <= 2 * std
    assert total >= 20
    assert inside >= 0.9 * total
