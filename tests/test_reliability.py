"""Honest refusal: a blind calibration on a road that is not one power law exits 3."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import road_env
from road_env import calibrate as cli
from road_env.calibration import Drive, UnreliableCalibration, calibrate, fit_tyre_ratios
from road_env.calibration.reliability import (
    MAX_BLIND_AIRBORNE,
    MAX_BLIND_SIGMA,
    MAX_PRIOR_SHIFT,
    blind_problems,
    reference_problems,
)
from road_env.gainfile import GainFile, read_gain_file, write_gain_file
from road_env.plants import NonlinearQuarterCar
from road_env.road_library import TEST_CARS, bent_profile, drive_profile
from road_env.vehicle import THESIS_CAR, QuarterCar

FS = 200.0
CAR = QuarterCar(ms=560.0, mu=38.0, ks=15500.0, cs=1900.0, kt=182000.0)


def bent_road(rng: np.random.Generator, n: int, spacing: float, bend: float) -> np.ndarray:
    """Random amplitudes and phases; w = 2 up to 0.4 cycles/m, ``2 + bend`` beyond."""
    freqs = np.fft.rfftfreq(n, spacing)
    psd = np.zeros_like(freqs)
    inside = (freqs >= 0.01) & (freqs <= 0.5 / spacing)
    f = freqs[inside]
    psd[inside] = 64e-6 * (f / 0.1) ** -2 * np.where(f > 0.4, (f / 0.4) ** -bend, 1.0)
    amplitude = np.sqrt(psd * freqs[1]) * (rng.standard_normal(freqs.size)
                                           + 1j * rng.standard_normal(freqs.size))
    z = np.fft.irfft(amplitude * n / 2.0, n)
    return z - z[0]


def drive(bend: float, seed: int = 1, speed: float = 15.0, duration: float = 30.0) -> Drive:
    rng = np.random.default_rng(seed)
    n = round(duration * FS)
    road = bent_road(rng, n, speed / FS, bend)
    accel = NonlinearQuarterCar(car=CAR).measure(road, FS)
    accel = accel + 0.02 * rng.standard_normal(accel.shape)
    return Drive(accel, FS, "both", speed, name="bent.csv")


@pytest.fixture(scope="module")
def bent():
    return drive(1.2)


def test_a_bent_road_is_refused_with_the_reason_and_what_would_help(bent):
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    with pytest.raises(UnreliableCalibration) as caught:
        calibrate(start, [bent])
    message = str(caught.value)
    assert "not one power law" in message and "surveyed section" in message
    assert "other speeds" in message  # one speed only
    forced = calibrate(start, [bent], force=True)
    assert forced.problems and "UNRELIABLE" in forced.gain_file.provenance.notes
    assert "UNRELIABLE" in forced.gain_file.provenance.optimiser
    assert any("UNRELIABLE" in line for line in forced.summary())


def test_a_power_law_road_with_random_amplitudes_is_accepted():
    fit = fit_tyre_ratios([drive(0.0, seed=2)], (THESIS_CAR.ms / THESIS_CAR.kt,
                                                  THESIS_CAR.mu / THESIS_CAR.kt))
    assert 0.7 < fit.misfit < 1.25
    assert max(abs(z) for z in fit.prior_shift) < MAX_PRIOR_SHIFT
    assert blind_problems(fit, [15.0]) == []


@pytest.mark.parametrize("seed", [0, 2])
def test_a_bent_road_that_passes_the_misfit_is_refused_by_the_prior_shift(seed):
    # The road library's bent road (w 2 -> 3.2 at 0.4 cycles/m) under the ks x3 car: the
    # spectrum's misfit and smoothed bend stay inside their limits, while the straight
    # prior has moved ms/kt by about 30 %; a baseline free to bend moves it back.
    car = TEST_CARS["production"]
    rng = np.random.default_rng(seed)
    profile = bent_profile(rng, 15.0 * 31 + 20, 0.01)
    measured = drive_profile(rng, car, profile, 15.0, FS, 30.0).measured
    fit = fit_tyre_ratios([Drive(measured, FS, "both", 15.0, name="bent.csv")],
                          (THESIS_CAR.ms / THESIS_CAR.kt, THESIS_CAR.mu / THESIS_CAR.kt))
    a_true = car.ratios(FS)[0]
    assert fit.a / a_true - 1 < -0.2  # the straight prior's bias
    assert abs(fit.bent.a / a_true - 1) < 0.1  # the bent baseline's answer is near
    assert blind_problems(dataclasses.replace(fit, prior_shift=(0.0, 0.0)), [15.0]) == []
    assert abs(fit.prior_shift[0]) > MAX_PRIOR_SHIFT
    (problem,) = blind_problems(fit, [15.0])
    assert "baseline free to bend moves ms/kt by +" in problem
    assert "other speeds" in problem and "surveyed section" in problem


def test_excitation_near_the_modes_and_reference_problems(bent):
    fit = fit_tyre_ratios([bent], (THESIS_CAR.ms / THESIS_CAR.kt,
                                   THESIS_CAR.mu / THESIS_CAR.kt))
    freqs, usable = fit.usable[0]
    quiet = dataclasses.replace(fit, misfit=1.0, systematic_db=0.0, prior_shift=(0.0, 0.0),
                                usable=((freqs, usable & (freqs < 6.0)),))
    problems = blind_problems(quiet, [15.0, 25.0], (1.2, 10.0))
    assert len(problems) == 1 and "wheel hop (10 Hz)" in problems[0]
    assert "another speed" in problems[0]

    from road_env.calibration.identify import CarIdentification

    weak = CarIdentification(
        names=("ks/ms", "cs/ms", "kt/ms", "mu/ms"), values=np.ones(4), stds=np.ones(4),
        identified=np.array([True, False, True, True]), correlation=np.eye(4),
        singular_values=np.ones(4), extras=np.array([1.0, 0.0, np.inf, 10.0]), misfit=1.0,
        relative_residual=0.1, noise_std=(0.05,), airborne_share=0.0,
        measured_airborne_share=None, sensors="sprung", evaluations=1)
    assert "does not identify cs/ms" in reference_problems(weak)[0]


def test_cli_exits_3_and_force_writes_the_file_marked(tmp_path, bent, capsys):
    t = np.arange(bent.n_samples) / FS
    path = tmp_path / "bent.csv"
    np.savetxt(path, np.column_stack([t, *bent.accelerations, np.full_like(t, 15.0)]),
               delimiter=",", header="time,sprung_accel,unsprung_accel,speed", comments="")
    start = tmp_path / "start.json"
    write_gain_file(start, GainFile.create_tyre_force(THESIS_CAR, FS))
    out = tmp_path / "cal.json"
    argv = ["--gains", str(start), "--input", str(path), "--output", str(out), "--quiet"]
    assert cli.main(argv) == 3
    err = capsys.readouterr().err
    assert "cannot support a blind calibration" in err and "Traceback" not in err
    assert not out.exists()
    assert cli.main([*argv, "--force"]) == 0
    assert "UNRELIABLE" in read_gain_file(out).provenance.notes


def test_iso_roads_are_not_refused():
    spec = road_env.Randomisation(road_classes=("C",), speed_range=(20.0, 20.0),
                                  parameter_spread=0.0, noise_std=0.02)
    rs = road_env.draw_road_set(np.random.default_rng(5), 1, duration=12.0, fs=FS, car=CAR,
                                randomisation=spec)
    result = calibrate(GainFile.create_tyre_force(THESIS_CAR, FS),
                       [Drive(rs.measured[0], FS, "both", 20.0)])
    assert result.problems == ()


def test_lift_off_and_unidentified_ratios_refuse_a_blind_fit():
    fit = fit_tyre_ratios([drive(0.0, seed=2)], (THESIS_CAR.ms / THESIS_CAR.kt,
                                                  THESIS_CAR.mu / THESIS_CAR.kt))
    assert blind_problems(fit, [15.0], airborne_share=MAX_BLIND_AIRBORNE,
                          relative_stds=(MAX_BLIND_SIGMA, 0.01)) == []  # at the limits
    (flying,) = blind_problems(fit, [15.0], airborne_share=0.0143)
    assert "leaves the road in 1.43 % of the samples" in flying and "--profile" in flying
    (weak,) = blind_problems(fit, [8.0, 15.0], relative_stds=(0.02, 3.87))
    assert "do not identify mu/kt (+-387 %)" in weak and "ms/kt" not in weak
    (nan,) = blind_problems(fit, [8.0, 15.0], relative_stds=(float("nan"), 0.01))
    assert "ms/kt (+-nan %)" in nan


def test_calibrate_refuses_a_drive_with_the_wheel_in_the_air():
    rng = np.random.default_rng(5)
    n = round(30.0 * FS)
    road = bent_road(rng, n, 15.0 / FS, 0.0) * 8.0  # class D-E at 15 m/s: the tyre hops
    accel = NonlinearQuarterCar(car=CAR).measure(road, FS)
    rough = Drive(accel + 0.02 * rng.standard_normal(accel.shape), FS, "both", 15.0,
                  name="rough.csv")
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    forced = calibrate(start, [rough], force=True)
    assert any("leaves the road in" in p for p in forced.problems)
    assert "% of the samples airborne" in forced.extra["tyre lift-off"]
