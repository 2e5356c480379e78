"""Blind tyre ratios from speed diversity: one bent-spectrum road driven at three speeds."""

from __future__ import annotations

import numpy as np
import pytest

from road_env.calibration import CalibrationError, Drive, UnreliableCalibration, calibrate
from road_env.calibration.speeds import (
    fit_tyre_ratios_across_speeds,
    segment_excess,
    speed_diverse,
)
from road_env.gainfile import GainFile
from road_env.plants import NonlinearQuarterCar
from road_env.vehicle import THESIS_CAR, QuarterCar

FS = 250.0
CAR = QuarterCar(ms=430.0, mu=56.0, ks=55000.0, cs=1800.0, kt=138000.0)
START = (THESIS_CAR.ms / THESIS_CAR.kt, THESIS_CAR.mu / THESIS_CAR.kt)


def bent_profile(rng: np.random.Generator, n: int, spacing: float) -> np.ndarray:
    """One road, random amplitudes: w = 2 up to 0.4 cycles/m, 3.2 beyond."""
    freqs = np.fft.rfftfreq(n, spacing)
    psd = np.zeros_like(freqs)
    inside = (freqs >= 0.01) & (freqs <= 10.0)
    f = freqs[inside]
    psd[inside] = 35e-6 * (f / 0.1) ** -2 * np.where(f > 0.4, (f / 0.4) ** -1.2, 1.0)
    amplitude = np.sqrt(psd * freqs[1]) * (rng.standard_normal(freqs.size)
                                           + 1j * rng.standard_normal(freqs.size))
    return np.fft.irfft(amplitude * n / 2.0, n)


@pytest.fixture(scope="module")
def drives() -> list[Drive]:
    rng = np.random.default_rng(4)
    spacing = 0.02
    profile = bent_profile(rng, 1 << 15, spacing)
    x = np.arange(profile.size) * spacing
    plant = NonlinearQuarterCar(car=CAR)
    out = []
    for speed in (8.0, 15.0, 25.0):
        t = np.arange(round(24.0 * FS)) / FS
        road = np.interp(speed * t, x, profile)
        road -= road[0]
        accel = plant.measure(road, FS) + 0.05 * rng.standard_normal((2, t.size))
        out.append(Drive(accel, FS, "both", speed, name=f"{speed:g} m/s"))
    return out


def test_spatial_spectra_agree_only_with_the_true_ratios(drives):
    fit = fit_tyre_ratios_across_speeds(drives, START)
    a, b = CAR.ms / CAR.kt, CAR.mu / CAR.kt
    assert abs(fit.a - a) < 3 * fit.a_std and abs(fit.a / a - 1) < 0.06
    assert abs(fit.b - b) < 3 * fit.b_std + 1.0 / (12 * FS * FS)
    assert fit.speeds == (8.0, 15.0, 25.0)


@pytest.mark.slow
def test_calibrate_uses_speed_diversity_where_the_power_law_fails(drives):
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    with pytest.raises(UnreliableCalibration, match="other speeds"):
        calibrate(start, drives[1:2])
    result = calibrate(start, drives)
    assert "speed criterion" in result.extra and not result.problems
    assert "speed diversity" in result.gain_file.provenance.notes
    assert result.gain_file.tyre_force.a == pytest.approx(CAR.ms / CAR.kt, rel=0.06)


def test_one_speed_is_not_diverse(drives):
    assert speed_diverse(drives) and not speed_diverse(drives[:1])
    with pytest.raises(CalibrationError, match="speeds at least"):
        fit_tyre_ratios_across_speeds(drives[1:2] * 2, START)


def stretch_drives(profile: np.ndarray, spacing: float, distance: float | None,
                   seconds: float = 24.0) -> list[Drive]:
    """The linear car (no noise) over ``profile`` at 8 and 15 m/s: the same ``distance`` m at
    both speeds, or ``seconds`` s at each (different stretches) when ``distance`` is None."""
    x = np.arange(profile.size) * spacing
    plant = NonlinearQuarterCar(car=CAR, rebound_factor=1.0, compression_factor=1.0,
                                progression_travel=1e9, bump_stop_gap=1e9,
                                tyre_lift_off=False)
    out = []
    for speed in (8.0, 15.0):
        duration = seconds if distance is None else distance / speed
        t = np.arange(round(duration * FS)) / FS
        road = np.interp(speed * t, x, profile)
        out.append(Drive(plant.measure(road - road[0], FS), FS, "both", speed,
                         name=f"{speed:g} m/s"))
    return out


def test_one_stretch_of_road_at_two_speeds_gives_the_ratios_whatever_its_spectrum():
    # A road whose second half is four times rougher than its first (not stationary): over
    # the same 190 m at both speeds, the recovered road is the same road, and the spectra
    # agree at the true ratios only. Driven 24 s at each speed instead (190 m, then 360 m:
    # the slow drive never reaches the rough half), they disagree at the true ratios.
    rng = np.random.default_rng(7)
    spacing = 0.02
    profile = bent_profile(rng, 1 << 15, spacing)
    profile[9500:] *= 2.0  # from 190 m on
    a, b = CAR.ms / CAR.kt, CAR.mu / CAR.kt - 1.0 / (12 * FS * FS)
    same = fit_tyre_ratios_across_speeds(stretch_drives(profile, spacing, 190.0), START)
    assert abs(same.a / a - 1) < 0.01 and abs(same.b / b - 1) < 0.01  # sampling: 0.3-0.5 %
    apart = fit_tyre_ratios_across_speeds(stretch_drives(profile, spacing, None), START)
    assert abs(apart.a / a - 1) > 0.05 or abs(apart.b / b - 1) > 0.05
    assert apart.residual_db > 5 * same.residual_db


def test_segment_excess_is_near_one_where_the_sigma_is_right(drives):
    fit = fit_tyre_ratios_across_speeds(drives, START)
    excess = segment_excess(drives, fit, START)
    assert excess is not None and all(0.1 < e < 3.0 for e in excess)
    assert segment_excess([d for d in drives], fit, START) == excess  # deterministic
    short = [Drive(d.accelerations[:, : round(15 * FS)], FS, "both", d.speed) for d in drives]
    assert segment_excess(short, fit, START) is None  # one 10 s segment per drive only


def test_gates_leave_spans_out_and_must_match_the_drives(drives):
    plain = fit_tyre_ratios_across_speeds(drives, START)
    open_gates = [np.zeros(d.n_samples, dtype=bool) for d in drives]
    assert fit_tyre_ratios_across_speeds(drives, START, gates=open_gates) == plain
    held = [g.copy() for g in open_gates]
    held[0][1000:1500] = True  # 2 s of the 8 m/s drive left out
    moved = fit_tyre_ratios_across_speeds(drives, START, gates=held)
    assert moved.a != plain.a and abs(moved.a / plain.a - 1) < 0.05
    with pytest.raises(ValueError, match="2 gates for 3 drives"):
        fit_tyre_ratios_across_speeds(drives, START, gates=open_gates[:2])
