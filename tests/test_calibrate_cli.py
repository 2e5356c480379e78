"""python -m road_env.calibrate: a round trip through the runtime, and the exit statuses."""

from __future__ import annotations

import numpy as np
import pytest

import road_env
from road_env import calibrate as cli
from road_env.gainfile import GainFile, read_gain_file, write_gain_file
from road_env.runtime import cli as runtime_cli
from road_env.vehicle import THESIS_CAR, QuarterCar

FS = 200.0
CAR = QuarterCar(ms=560.0, mu=38.0, ks=15500.0, cs=1900.0, kt=182000.0)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("calibrate")
    spec = road_env.Randomisation(road_classes=("C",), speed_range=(20.0, 20.0),
                                  parameter_spread=0.0, noise_std=0.02)
    rs = road_env.draw_road_set(np.random.default_rng(5), 1, duration=12.0, fs=FS, car=CAR,
                                randomisation=spec)
    t = np.arange(rs.n_samples) / FS
    accel = rs.measured[0]
    paths = {"drive": folder / "drive.csv", "nospeed": folder / "nospeed.csv",
             "road": folder / "road.csv", "start": folder / "start.json",
             "fast": folder / "fast.json"}
    np.savetxt(paths["drive"], np.column_stack([t, accel[0], accel[1], np.full_like(t, 20.0)]),
               delimiter=",", header="time,sprung_accel,unsprung_accel,speed", comments="")
    np.savetxt(paths["nospeed"], np.column_stack([t, accel[0], accel[1]]), delimiter=",",
               header="time,sprung_accel,unsprung_accel", comments="")
    np.savetxt(paths["road"], np.column_stack([t, rs.road[0]]), delimiter=",",
               header="time,road", comments="")
    write_gain_file(paths["start"], GainFile.create_tyre_force(THESIS_CAR, FS))
    write_gain_file(paths["fast"], GainFile.create_tyre_force(THESIS_CAR, 2 * FS))
    return {name: str(path) for name, path in paths.items()}, folder


def test_round_trip_blind_then_runtime(files, capsys):
    paths, folder = files
    cal = str(folder / "cal.json")
    assert cli.main(["--gains", paths["start"], "--input", paths["drive"], "--output", cal]) == 0
    err = capsys.readouterr().err
    assert "ms/kt" in err and "+-" in err and "spectrum check" in err
    gain_file = read_gain_file(cal)
    assert gain_file.method == "tyre-force"
    assert gain_file.car.ms / gain_file.car.kt == pytest.approx(CAR.ms / CAR.kt, rel=0.03)
    assert "drive.csv" in gain_file.provenance.notes
    out = str(folder / "road_out.csv")
    assert runtime_cli.main(["--gains", cal, "--input", paths["drive"], "--output", out,
                             "--quiet"]) == 0
    assert np.loadtxt(out, delimiter=",", skiprows=1).shape == (round(12.0 * FS), 2)


def test_reference_and_speed_option(files, capsys):
    paths, folder = files
    cal = str(folder / "ref.json")
    assert cli.main(["--gains", paths["start"], "--input", paths["nospeed"], "--profile",
                     paths["road"], "--output", cal, "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert "reference" in read_gain_file(cal).provenance.optimiser
    assert cli.main(["--gains", paths["start"], "--input", paths["nospeed"], "--speed", "20",
                     "--output", cal, "--quiet"]) == 0


@pytest.mark.parametrize(("args", "status", "message"), [
    (["--input", "{nospeed}"], 3, "no speed"),
    (["--input", "{drive}", "--gains", "{fast}"], 3, "the start gain file runs at 400 Hz"),
    (["--input", "{missing}"], 2, "No such file"),
    (["--input", "{road}"], 2, "no sprung_accel or unsprung_accel"),
    (["--input", "{drive}", "--speed", "-1"], 2, "--speed: must be a finite number above 0"),
])
def test_exit_statuses(files, capsys, args, status, message):
    paths, folder = files
    paths = {**paths, "missing": str(folder / "missing.csv")}
    argv = ["--gains", paths["start"], "--output", str(folder / "never.json")]
    argv += [a.format(**paths) for a in args]
    assert cli.main(argv) == status
    assert message in capsys.readouterr().err
    assert not (folder / "never.json").exists()


@pytest.mark.slow
def test_body_sensor_reference_identifies_and_retunes(tmp_path, capsys):
    from road_env.plants import NonlinearQuarterCar

    stiff = QuarterCar(ms=430.0, mu=56.0, ks=55000.0, cs=1800.0, kt=138000.0)
    spec = road_env.Randomisation(road_classes=("C",), speed_range=(15.0, 15.0),
                                  parameter_spread=0.0, noise_std=0.05)
    rs = road_env.draw_road_set(np.random.default_rng(7), 1, duration=12.0, fs=FS,
                                sensors="both", randomisation=spec,
                                plant=NonlinearQuarterCar(car=stiff))
    t = np.arange(rs.n_samples) / FS
    drive, road = tmp_path / "phone.csv", tmp_path / "road.csv"
    np.savetxt(drive, np.column_stack([t, rs.measured[0, 0]]), delimiter=",",
               header="time,sprung_accel", comments="")
    np.savetxt(road, np.column_stack([t, rs.road[0]]), delimiter=",", header="time,road",
               comments="")
    start = tmp_path / "start.json"
    write_gain_file(start, GainFile.create(THESIS_CAR, "sprung", 347.0, [1287.0], FS))
    cal = tmp_path / "cal.json"
    assert cli.main(["--gains", str(start), "--input", str(drive), "--profile", str(road),
                     "--output", str(cal), "--retune-budget", "12", "--switched-budget",
                     "0"]) == 0
    err = capsys.readouterr().err
    assert "ks/ms" in err and "identified" in err and "re-tuned" in err
    gain_file = read_gain_file(cal)
    assert gain_file.method == "observer"
    assert gain_file.sensors == "sprung" and gain_file.G != 347.0
    assert gain_file.car.ks / gain_file.car.ms == pytest.approx(stiff.ks / stiff.ms, rel=0.02)
    # The car's 3:1 damper is identified: the switched smoother is tuned and validated too.
    assert cli.main(["--gains", str(start), "--input", str(drive), "--profile", str(road),
                     "--output", str(cal), "--retune-budget", "12", "--switched-budget",
                     "12"]) == 0
    err = capsys.readouterr().err
    assert "validation: relative RMS error" in err
    gain_file = read_gain_file(cal)
    assert gain_file.method == "kalman" and gain_file.sensors == "sprung"
    assert gain_file.kalman.rebound_compression == pytest.approx(3.0, rel=0.1)
    assert "switched smoother" in gain_file.provenance.notes
    assert cli.main(["--gains", str(start), "--input", str(drive), "--profile", str(road),
                     "--output", str(cal), "--switched-budget", "1001"]) == 2
    assert cli.main(["--gains", str(start), "--input", str(drive), "--profile", str(road),
                     "--output", str(cal), "--retune-budget", "-1"]) == 2
