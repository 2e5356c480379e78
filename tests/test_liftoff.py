"""Tyre lift-off found from the accelerations: against the plant's own contact force."""

from __future__ import annotations

import numpy as np
import pytest

import road_env
from road_env.calibration import Drive, calibrate, reference_tyre_ratios
from road_env.calibration.liftoff import airborne_mask, airborne_share, spread_mask
from road_env.calibration.spectra import accelerometer_noise_std
from road_env.gainfile import GainFile
from road_env.plants import NonlinearQuarterCar
from road_env.vehicle import THESIS_CAR, QuarterCar

#: A light, stiff-tyred car whose wheel leaves a rough road at low speed.
HOPPER = QuarterCar(ms=400.0, mu=60.0, ks=22000.0, cs=1200.0, kt=260000.0)


@pytest.fixture(scope="module")
def rough():
    plant = NonlinearQuarterCar(car=HOPPER, sensors="both")
    spec = road_env.Randomisation(road_classes=("E",), speed_range=(8.0, 8.0),
                                  parameter_spread=0.0, noise_std=0.0)
    rs = road_env.draw_road_set(np.random.default_rng(3), 1, duration=10.0, fs=200.0,
                                sensors="both", randomisation=spec, plant=plant)
    truth = plant.simulate(rs.road[0], rs.fs).airborne
    return rs, truth


def test_airborne_samples_found_from_both_accelerometers(rough):
    rs, truth = rough
    assert 0.005 < truth.mean() < 0.3  # the case lifts off, but not always
    found = airborne_mask(rs.measured[0], HOPPER.mu / HOPPER.ms)
    # Every sample in the air is found; the few extra are the tyre's last 2 % of load.
    assert np.all(found[truth])
    assert found.sum() <= 1.2 * truth.sum()
    noisy = rs.measured[0] + 0.05 * np.random.default_rng(0).standard_normal(rs.measured[0].shape)
    found_noisy = airborne_mask(noisy, HOPPER.mu / HOPPER.ms, noise_std=0.05)
    assert np.mean(found_noisy[truth]) > 0.99
    assert airborne_share(found) == pytest.approx(found.mean())


def test_no_lift_off_on_a_smooth_road():
    plant = NonlinearQuarterCar(car=HOPPER, sensors="both")
    spec = road_env.Randomisation(road_classes=("A",), speed_range=(20.0, 20.0),
                                  parameter_spread=0.0, noise_std=0.05)
    rs = road_env.draw_road_set(np.random.default_rng(1), 1, duration=5.0, fs=200.0,
                                sensors="both", randomisation=spec, plant=plant)
    assert not airborne_mask(rs.measured[0], HOPPER.mu / HOPPER.ms, noise_std=0.05).any()


def test_the_mask_needs_the_identified_mu_per_ms(rough):
    """With the sprung channel's noise (the unsprung one's is an upper bound here), the
    start car's mu/ms misses most of the flights; the reference tyre fit's finds them."""
    rs, truth = rough
    sigma = accelerometer_noise_std(rs.measured[0][0], rs.fs)
    assert sigma < 0.1 * accelerometer_noise_std(rs.measured[0][1], rs.fs)
    start = airborne_mask(rs.measured[0], THESIS_CAR.mu / THESIS_CAR.ms, noise_std=sigma)
    assert np.mean(start[truth]) < 0.2
    fit = reference_tyre_ratios([Drive(rs.measured[0], rs.fs, "both", 8.0, rs.road[0])])
    mu_per_ms = (fit.b + 1 / (12 * rs.fs ** 2)) / fit.a  # the car's mu, not the recovery's
    assert mu_per_ms == pytest.approx(HOPPER.mu / HOPPER.ms, rel=0.01)
    found = airborne_mask(rs.measured[0], mu_per_ms, noise_std=sigma)
    assert np.all(found[truth]) and found.sum() <= 1.05 * truth.sum()


def test_spread_and_bad_input():
    mask = np.zeros(100, dtype=bool)
    mask[50] = True
    assert np.flatnonzero(spread_mask(mask, 100.0, 0.03)).tolist() == list(range(47, 54))
    with pytest.raises(ValueError, match="both accelerometers"):
        airborne_mask(np.zeros((1, 10)), 0.1)
    with pytest.raises(ValueError, match="mu_per_ms"):
        airborne_mask(np.zeros((2, 10)), 0.0)


@pytest.mark.slow
def test_calibrate_reports_and_leaves_out_the_airborne_share(rough):
    rs, truth = rough
    drive = Drive(rs.measured[0], rs.fs, "both", 8.0, rs.road[0], name="rough.csv")
    start = GainFile.create(THESIS_CAR, "sprung", 347.0, [1287.0], rs.fs)
    result = calibrate(start, [drive], retune_budget=0)
    text = result.extra["tyre lift-off"]
    assert "airborne" in text and "left out of the fit" in text
    share = float(text.split(" %")[0])
    # The mask at the tyre fit's mu/ms (the start car's found 1.25 % of 11 %).
    assert share == pytest.approx(100 * truth.mean(), abs=100 * 0.15 * truth.mean() + 0.05)
    assert "tyre lift-off" in result.gain_file.provenance.notes
    car = result.gain_file.car
    assert car.kt / car.ms == pytest.approx(HOPPER.kt / HOPPER.ms, rel=0.01)
    assert car.mu / car.ms == pytest.approx(HOPPER.mu / HOPPER.ms, rel=0.01)
