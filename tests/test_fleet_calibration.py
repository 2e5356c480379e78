"""Blind calibration from many drives: the streamed accumulator and its joint fit."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from road_env import calibrate as cli
from road_env import iso8608_profile
from road_env.calibration import CalibrationError, UnreliableCalibration, fleet
from road_env.calibration.fleet import SpectralAccumulator, calibrate_fleet, fit_fleet
from road_env.gainfile import GainFile, read_gain_file, write_gain_file
from road_env.plants import LinearQuarterCar
from road_env.vehicle import THESIS_CAR, QuarterCar

ROOT = Path(__file__).resolve().parents[1]
FS = 200.0
CAR = QuarterCar(ms=430.0, mu=56.0, ks=24000.0, cs=1500.0, kt=165000.0)
START = (THESIS_CAR.ms / THESIS_CAR.kt, THESIS_CAR.mu / THESIS_CAR.kt)
MU_MS = THESIS_CAR.mu / THESIS_CAR.ms


def accumulator(**options) -> SpectralAccumulator:
    return SpectralAccumulator(FS, START, MU_MS, window_s=options.pop("window_s", 4.0),
                               **options)


def noise_drive(rng: np.random.Generator, seconds: float, speed: float = 12.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Any signals: the accumulator's bookkeeping does not care what they are."""
    n = round(seconds * FS)
    return rng.standard_normal((2, n)), speed * (1.0 + 0.01 * np.sin(np.arange(n) / FS))


def test_any_chunking_gives_the_same_state():
    accel, speed = noise_drive(np.random.default_rng(0), 30.0)
    whole = accumulator()
    whole.push(accel, speed)
    chunked = accumulator()
    cuts = np.sort(np.random.default_rng(1).integers(0, accel.shape[1], 40))
    for piece_a, piece_v in zip(np.split(accel, cuts, axis=1), np.split(speed, cuts),
                                strict=True):
        chunked.push(piece_a, piece_v)
    assert whole.counts == chunked.counts and whole.counts["kept"] >= 10
    for key, value in whole.state().items():
        np.testing.assert_allclose(chunked.state()[key], value, rtol=1e-12, atol=0)


def test_merge_is_the_state_of_both_streams():
    rng = np.random.default_rng(2)
    drives = [noise_drive(rng, 20.0, speed) for speed in (8.0, 12.0, 20.0)]
    one = accumulator()
    for k, (accel, speed) in enumerate(drives):
        one.push(accel, speed, name=f"drive {k}")
        one.end_drive()
    parts = [accumulator() for _ in drives]
    for k, (part, (accel, speed)) in enumerate(zip(parts, drives, strict=True)):
        part.push(accel, speed, name=f"drive {k}")
        part.end_drive()
    merged = parts[2].merge(parts[0]).merge(parts[1])  # in any order
    assert merged.counts == one.counts and merged.counts["drives"] == 3
    for key, value in one.state().items():
        np.testing.assert_allclose(merged.state()[key], value, rtol=1e-12, atol=1e-300)


def test_state_does_not_grow_with_the_hours():
    rng = np.random.default_rng(3)
    short, long = accumulator(), accumulator()
    accel, speed = noise_drive(rng, 40.0)
    short.push(accel, speed)
    for _ in range(5):
        long.push(accel, speed)
    assert long.counts["kept"] > 4 * short.counts["kept"]
    assert long.state_nbytes == short.state_nbytes
    assert long._buffer.shape[1] < long.length  # only the pending part of a window


def test_windows_with_a_varying_speed_or_a_lift_off_are_dropped():
    rng = np.random.default_rng(4)
    acc = accumulator()
    n = round(8.0 * FS)
    acc.push(0.1 * rng.standard_normal((2, n)), np.linspace(10.0, 14.0, n))  # 40 % ramp
    flying = 0.1 * rng.standard_normal((2, n))
    flying[:, 300:320] = -(1.0 + MU_MS) * 9.81 / (1.0 + MU_MS)  # contact force zero
    acc.push(flying, 12.0)
    shares = acc.shares()
    assert acc.counts["speed"] >= 2 and acc.counts["airborne"] >= 1
    assert shares["kept"] < 1.0 and 0 < shares["airborne_samples"] < 0.05


@pytest.mark.parametrize("accel, speed, match", [
    (np.full((2, 100), np.nan), 10.0, "not finite"),
    (np.zeros((2, 100)), -5.0, "positive"),
    (np.zeros((3, 100)), 10.0, r"shape \(2, n_samples\)"),
    (np.zeros((2, 100)), np.ones(99), "one per sample"),
])
def test_bad_input_is_named(accel, speed, match):
    with pytest.raises(ValueError, match=match):
        accumulator().push(accel, speed, name="drive.csv")


def test_accumulators_of_other_rates_do_not_merge():
    other = SpectralAccumulator(2 * FS, START, MU_MS, window_s=4.0)
    with pytest.raises(ValueError, match="different settings"):
        accumulator().merge(other)


def test_too_little_driving_is_refused():
    acc = accumulator()
    acc.push(*noise_drive(np.random.default_rng(5), 5.0))
    with pytest.raises(CalibrationError, match="too little usable driving"):
        fit_fleet(acc, START)


def drives_of(car: QuarterCar, speeds, seconds: float, seed: int):
    """A car's drives at ``speeds`` over one ISO C road (exact linear plant, noise)."""
    rng = np.random.default_rng(seed)
    profile = iso8608_profile(rng, "C", 6000.0, 0.02)
    plant = LinearQuarterCar(car, "both")
    for speed in speeds:
        n = round(seconds * FS)
        x = rng.uniform(0.0, 2000.0) + speed * np.arange(n) / FS
        road = np.interp(x, profile.distance, profile.elevation)
        yield plant.measure(road - road[0], FS) + 0.05 * rng.standard_normal((2, n)), speed


@pytest.fixture(scope="module")
def fleet_fit():
    acc = SpectralAccumulator(FS, START, MU_MS)
    for k, (accel, speed) in enumerate(drives_of(CAR, (8.0, 11.0, 15.0, 20.0, 26.0),
                                                 96.0, 6)):
        acc.push(accel, speed, name=f"drive {k}")
        acc.end_drive()
    return fit_fleet(acc, START)


def test_known_car_from_drives_at_several_speeds(fleet_fit):
    a, b = CAR.ms / CAR.kt, CAR.mu / CAR.kt - 1.0 / (12.0 * FS * FS)
    assert fleet_fit.method == "speed criterion" and len(fleet_fit.speeds) == 5
    assert abs(fleet_fit.a - a) < 2.5 * fleet_fit.a_std and abs(fleet_fit.a / a - 1) < 0.06
    assert abs(fleet_fit.b - b) < 2.5 * fleet_fit.b_std and abs(fleet_fit.b / b - 1) < 0.06
    # 28 % off at the start: the fit moved, and says how well it knows.
    assert abs(START[0] / a - 1) > 0.25 and 0 < fleet_fit.a_std < 0.05 * a
    assert fleet_fit.suspension.ks_per_ms == pytest.approx(CAR.ks / CAR.ms, rel=0.05)


def test_one_speed_takes_the_power_law_prior():
    acc = SpectralAccumulator(FS, START, MU_MS)
    for accel, speed in drives_of(CAR, (15.0,), 96.0, 7):
        acc.push(accel, speed)
    fit = fit_fleet(acc, START, modes_hz=CAR.undamped_natural_frequencies())
    assert fit.method == "power law" and fit.spectrum is not None
    assert fit.a == pytest.approx(CAR.ms / CAR.kt, rel=0.1)
    # the bent baseline's fit rides along, as for whole drives; a power-law road keeps it near
    assert fit.spectrum.bent is not None and max(map(abs, fit.spectrum.prior_shift)) < 2.5


# -- the command line ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def drive_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fleet")
    for k, (accel, speed) in enumerate(drives_of(CAR, (8.0, 12.0, 19.0), 64.0, 8)):
        t = np.arange(accel.shape[1]) / FS
        ramp = speed * (1.0 + 0.02 * np.sin(2 * np.pi * t / 60.0))  # speed varying a little
        np.savetxt(folder / f"drive_{k}.csv", np.column_stack([t, accel[0], accel[1], ramp]),
                   delimiter=",", header="time,sprung_accel,unsprung_accel,speed",
                   comments="", fmt="%.9g")
    write_gain_file(folder / "start.json", GainFile.create_tyre_force(THESIS_CAR, FS))
    return folder


def test_cli_calibrates_from_a_pattern_of_drives(drive_files, capsys):
    output = drive_files / "cal.json"
    assert cli.main(["--gains", str(drive_files / "start.json"), "--fleet", "--input",
                     str(drive_files / "drive_*.csv"), "--output", str(output)]) == 0
    err = capsys.readouterr().err
    assert "drive_2.csv" in err and "speed criterion over" in err
    gain_file = read_gain_file(output)
    assert "blind fleet" in gain_file.provenance.optimiser
    assert gain_file.tyre_force.a == pytest.approx(CAR.ms / CAR.kt, rel=0.08)


@pytest.mark.parametrize("edit, status, message", [
    (lambda lines: lines.__setitem__(500, lines[500].replace(lines[500].split(",")[1], "nan",
                                                             1)),
     3, "line 501: sprung_accel is nan"),
    (lambda lines: lines.__setitem__(900, ",".join([*lines[900].split(",")[:3], "-3\n"])),
     3, "line 901: speed is -3.0 m/s"),
    (lambda lines: lines.__delitem__(70000 % len(lines)), 3, "time step"),
    (lambda lines: lines.__setitem__(0, "time,sprung_accel,speed\n"), 2, "unsprung_accel"),
])
def test_cli_names_the_bad_line(drive_files, tmp_path, capsys, edit, status, message):
    lines = (drive_files / "drive_1.csv").read_text().splitlines(keepends=True)
    edit(lines)
    bad = tmp_path / "bad.csv"
    bad.write_text("".join(lines))
    output = tmp_path / "never.json"
    assert cli.main(["--gains", str(drive_files / "start.json"), "--fleet", "--quiet",
                     "--input", str(drive_files / "drive_0.csv"), "--input", str(bad),
                     "--output", str(output)]) == status
    err = capsys.readouterr().err
    assert message in err and "bad.csv" in err and "Traceback" not in err
    assert not output.exists()


def test_cli_fleet_refuses_what_it_cannot_do(drive_files, tmp_path, capsys):
    start = str(drive_files / "start.json")
    out = str(tmp_path / "c.json")
    for extra, message in ((["--input", str(tmp_path / "none_*.csv")], "matches no file"),
                           (["--input", str(drive_files / "drive_0.csv"), "--profile",
                             str(drive_files / "drive_0.csv")], "--profile"),
                           (["--input", str(drive_files / "drive_0.csv"), "--input",
                             str(drive_files / "./drive_0.csv")], "same file")):
        assert cli.main(["--gains", start, "--fleet", "--output", out, *extra]) == 2
        assert message in capsys.readouterr().err


def test_calibrate_fleet_writes_either_structure():
    acc = SpectralAccumulator(FS, START, MU_MS)
    for k, (accel, speed) in enumerate(drives_of(CAR, (8.0, 13.0, 21.0), 64.0, 9)):
        acc.push(accel, speed, name=f"drive {k}")
        acc.end_drive()
    tyre = calibrate_fleet(GainFile.create_tyre_force(THESIS_CAR, FS), acc)
    observer = calibrate_fleet(GainFile.create(THESIS_CAR, "both", 1.0, [3.0, 30.0], FS), acc)
    assert tyre.gain_file.method == "tyre-force" and observer.gain_file.method == "observer"
    for result in (tyre, observer):
        car = result.gain_file.car
        assert car.ms == THESIS_CAR.ms  # kept: the accelerations show ratios only
        assert car.ms / car.kt == pytest.approx(CAR.ms / CAR.kt, rel=0.08)
        assert car.ks / car.ms == pytest.approx(CAR.ks / CAR.ms, rel=0.05)
        assert "blind fleet" in result.gain_file.provenance.optimiser
        assert "3 drive(s)" in result.notes and not result.problems
    with pytest.raises(CalibrationError, match="sampled at 200 Hz"):
        calibrate_fleet(GainFile.create_tyre_force(THESIS_CAR, 2 * FS), acc)


@pytest.mark.slow
def test_stated_sigma_covers_the_truth_on_simulated_fleets():
    """The benchmark's fleets (city, rural and highway drives over the road library, speed
    varying, lift-off), 30 min each, two per test car: at least 90 % of the ratios within
    2 sigma, none more than 10 % off."""
    spec = importlib.util.spec_from_file_location(
        "bench_fleet_calibration", ROOT / "benchmarks" / "bench_fleet_calibration.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    z, errors = [], []
    for _, car in sorted(bench.TEST_CARS.items()):
        truth = car.ratios(bench.FS)
        for k in range(2):
            rng = np.random.default_rng(11 + 100 * k + 7)
            acc, _, _ = bench.accumulate(bench.fleet(rng, car, 0.5))
            fit = fit_fleet(acc, bench.START_RATIOS)
            for value, std, true in ((fit.a, fit.a_std, truth[0]), (fit.b, fit.b_std, truth[1])):
                z.append(abs(value - true) / std)
                errors.append(abs(value / true - 1))
    assert np.mean(np.array(z) <= 2.0) >= 0.9, z
    assert max(errors) < 0.10, errors


def test_one_speed_on_a_bent_road_is_refused_with_the_reason():
    from road_env.road_library import TEST_CARS, bent_profile, drive_profile

    car = TEST_CARS["compact"]
    rng = np.random.default_rng(3)
    drive = drive_profile(rng, car, bent_profile(rng, 3000.0, 0.02), 15.0, FS, 120.0)
    acc = accumulator(window_s=16.0)
    acc.push(drive.measured, 15.0)
    fit = fit_fleet(acc, START, modes_hz=THESIS_CAR.undamped_natural_frequencies())
    assert fit.method == "power law" and abs(fit.a / car.ratios(FS)[0] - 1) > 0.15
    assert any("not one power law" in p and "other speeds" in p for p in fit.problems)
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    with pytest.raises(UnreliableCalibration, match="other speeds"):
        calibrate_fleet(start, acc)
    forced = calibrate_fleet(start, acc, force=True)
    assert forced.gain_file.provenance.optimiser.endswith("UNRELIABLE")


def test_a_ratio_the_drives_do_not_fix_is_refused(monkeypatch):
    acc = SpectralAccumulator(FS, START, MU_MS)
    for k, (accel, speed) in enumerate(drives_of(CAR, (8.0, 11.0), 32.0, 10)):
        acc.push(accel, speed, name=f"drive {k}")
        acc.end_drive()
    fit = fit_fleet(acc, START)
    assert not fit.problems and fit.a_std / fit.a > 0.05  # two short drives: a loose fit
    monkeypatch.setattr(fleet, "MAX_SIGMA", 0.05)
    with pytest.raises(UnreliableCalibration, match=r"do not fix ms/kt \(\+-\d+ %\).*more hours"):
        calibrate_fleet(GainFile.create_tyre_force(THESIS_CAR, FS), acc)


def test_cli_one_speed_on_an_iso_road_takes_the_power_law(drive_files, capsys):
    output = drive_files / "one.json"
    assert cli.main(["--gains", str(drive_files / "start.json"), "--fleet", "--input",
                     str(drive_files / "drive_1.csv"), "--output", str(output)]) == 0
    assert "power law over" in capsys.readouterr().err
    assert read_gain_file(output).tyre_force.a == pytest.approx(CAR.ms / CAR.kt, rel=0.08)


@pytest.mark.slow
def test_cli_jobs_add_the_files_spectra_to_the_same_answer(drive_files, tmp_path, capsys):
    start = str(drive_files / "start.json")
    pattern = str(drive_files / "drive_*.csv")
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    assert cli.main(["--gains", start, "--fleet", "--quiet", "--input", pattern,
                     "--output", str(one)]) == 0
    assert cli.main(["--gains", start, "--fleet", "--quiet", "--jobs", "2", "--input",
                     pattern, "--output", str(two)]) == 0
    a, b = read_gain_file(one).tyre_force, read_gain_file(two).tyre_force
    assert b.a == pytest.approx(a.a, rel=1e-9) and b.b == pytest.approx(a.b, rel=1e-9)
    lines = (drive_files / "drive_1.csv").read_text().splitlines(keepends=True)
    lines[700] = "x" + lines[700]
    bad = tmp_path / "bad.csv"
    bad.write_text("".join(lines))
    assert cli.main(["--gains", start, "--fleet", "--quiet", "--jobs", "2", "--input",
                     str(drive_files / "drive_0.csv"), "--input", str(bad), "--output",
                     str(tmp_path / "never.json")]) == 3
    assert "bad.csv: line 701" in capsys.readouterr().err
    assert not (tmp_path / "never.json").exists()
