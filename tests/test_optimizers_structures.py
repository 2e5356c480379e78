"""Both recovery structures in an observer comparison, and the judging path of issue 10:
compare (both accelerometers) exports START, calibrate makes CAL from a drive, the runtime
runs CAL."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

import road_env
from optimizers import structures
from optimizers.compare import export_comparison, run_comparison
from optimizers.problem import ProblemSettings, TestScore
from optimizers.reporting import caption
from optimizers.reporting.page import write_page
from optimizers.structures import (
    OBSERVER_CALIBRATED,
    TYRE_FORCE_CALIBRATED,
    TYRE_FORCE_NOMINAL,
    StructureRow,
    Structures,
    export_choice,
)
from road_env import calibrate as calibrate_cli
from road_env.filters import HighPass
from road_env.gainfile import GainFile, read_gain_file
from road_env.runtime import cli as runtime_cli
from road_env.vehicle import THESIS_CAR, QuarterCar

FS = 200.0
#: Both accelerometers; 3 training drives x 8 s, enough for a joint blind calibration.
SETTINGS = ProblemSettings(sensors="both", n_roads=3, duration=8.0, fs=FS, n_test_roads=3)
#: The car of the judging drives, 8-10 % off the thesis car (linear here: seconds).
CAR = QuarterCar(ms=545.0, mu=45.5, ks=19440.0, cs=1350.0, kt=165000.0)


@pytest.fixture(scope="module")
def comparison():
    with pytest.MonkeyPatch.context() as patch:  # one check drive: seconds, not ten
        patch.setattr(structures, "CHECK_DRIVES", 1)
        return run_comparison(SETTINGS, ["random"], 8, [0], adaptive_test=(1, 10.0),
                              reference=False)


def drive_csv(path, seed: int) -> np.ndarray:
    """A 20 s drive of the off-nominal car as the runtime's CSV; returns its true road."""
    spec = road_env.Randomisation(road_classes=("C",), speed_range=(20.0, 20.0),
                                  parameter_spread=0.0, noise_std=0.05)
    rs = road_env.draw_road_set(np.random.default_rng(seed), 1, duration=20.0, fs=FS,
                                sensors="both", car=CAR, randomisation=spec)
    t = np.arange(rs.n_samples) / FS
    np.savetxt(path, np.column_stack([t, rs.measured[0, 0], rs.measured[0, 1],
                                      np.full_like(t, 20.0)]),
               delimiter=",", header="time,sprung_accel,unsprung_accel,speed", comments="")
    return rs.road[0]


def band_error(recovered: np.ndarray, road: np.ndarray) -> float:
    """Relative RMS error in 1-20 Hz, 3 s left out at each end (as issue 10 is judged)."""
    sos = scipy.signal.butter(4, [1.0, 20.0], "bandpass", fs=FS, output="sos")
    window = slice(round(3 * FS), -round(3 * FS))
    e = scipy.signal.sosfiltfilt(sos, recovered)[window]
    t = scipy.signal.sosfiltfilt(sos, HighPass().zero_phase(road, FS))[window]
    return float(np.sqrt(np.sum((e - t) ** 2) / np.sum(t ** 2)))


def test_the_structure_rows_are_scored_on_the_same_test_drives(comparison):
    structures = comparison.structures
    names = [row["optimizer"] for row in comparison.rows()]
    assert names[:4] == ["random", TYRE_FORCE_NOMINAL, TYRE_FORCE_CALIBRATED,
                         OBSERVER_CALIBRATED]
    nominal = structures.rows[0]
    assert nominal.test.per_road.shape == (SETTINGS.n_test_roads,)
    np.testing.assert_allclose(nominal.parameters[:2], [THESIS_CAR.ms / THESIS_CAR.kt,
                                                        THESIS_CAR.mu / THESIS_CAR.kt])
    # The observer winner's own row and the candidate the export compares are one score.
    assert structures.observer.test.penalty == comparison.runs["random"][0].test.penalty
    # Calibrated from the training drives, never the test drives; the randomised cars
    # average to about the nominal one.
    calibrated = structures.rows[1]
    assert "training drive" in calibrated.gain_file.provenance.notes
    assert calibrated.parameters[0] == pytest.approx(nominal.parameters[0], rel=0.1)
    assert structures.calibration_drives == SETTINGS.n_roads
    assert all(math.isfinite(row.check_penalty) for row in structures.rows)
    assert "--export writes" in caption(comparison)


def test_the_report_page_names_the_exported_row(comparison, tmp_path):
    page = write_page(comparison, tmp_path, []).read_text()
    name = export_choice(comparison.structures).row.name
    assert f"--export writes <strong>{name}</strong>" in page
    assert TYRE_FORCE_NOMINAL in page and OBSERVER_CALIBRATED in page


def test_processes_give_the_serial_rows(comparison):
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(structures, "CHECK_DRIVES", 1)
        parallel = run_comparison(SETTINGS, ["random"], 8, [0], adaptive_test=(1, 10.0),
                                  reference=False, jobs=2)
    for serial_row, row in zip(comparison.structures.rows, parallel.structures.rows,
                               strict=True):
        assert row.name == serial_row.name
        assert row.test.penalty == serial_row.test.penalty
        assert row.check_penalty == serial_row.check_penalty
    assert ([r["optimizer"] for r in comparison.rows()]
            == [r["optimizer"] for r in parallel.rows()])


def test_judging_path_compare_export_calibrate_runtime(comparison, tmp_path):
    start = tmp_path / "START.json"
    written = export_comparison(comparison, start)
    choice = export_choice(comparison.structures)
    assert written == [start]
    start_file = read_gain_file(start)
    # On the nonlinear check drives the observer's linear model loses several fold: the
    # tyre-force recovery is exported, at the run's sample rate and high-pass.
    assert choice.row.method == "tyre-force" == start_file.method
    assert start_file.sample_rate_hz == FS and start_file.highpass == HighPass()
    assert start_file.provenance.heldout_penalty == choice.row.test.penalty
    drive, other = tmp_path / "drive.csv", tmp_path / "other.csv"
    drive_csv(drive, 11)
    road = drive_csv(other, 12)
    cal = tmp_path / "CAL.json"
    assert calibrate_cli.main(["--gains", str(start), "--input", str(drive), "--output",
                               str(cal), "--quiet"]) == 0
    cal_file = read_gain_file(cal)
    assert cal_file.method == "tyre-force" and cal_file.sample_rate_hz == FS
    assert cal_file.tyre_force.a == pytest.approx(CAR.ms / CAR.kt, rel=0.02)
    assert cal_file.tyre_force.b == pytest.approx(CAR.mu / CAR.kt, rel=0.03)
    errors = {}
    for name, path in (("start", start), ("calibrated", cal)):
        out = tmp_path / f"road_{name}.csv"
        assert runtime_cli.main(["--gains", str(path), "--input", str(other), "--output",
                                 str(out), "--quiet"]) == 0
        errors[name] = band_error(np.loadtxt(out, delimiter=",", skiprows=1)[:, 1], road)
    assert errors["calibrated"] < 0.03 < errors["start"]


def fake_row(name: str, method: str, test: float, check: float) -> StructureRow:
    score = TestScore(test, 100 * math.sqrt(test), 0.0, True, np.array([test]))
    return StructureRow(name, method, np.zeros(3), THESIS_CAR, score,
                        GainFile.create_tyre_force(THESIS_CAR, FS), check, "")


@pytest.mark.parametrize("observer, tyre, chosen", [
    ((0.95, 5.0), (1.0, 1.0), "tyre-force"),   # 5 % better on test, 5x worse on the check
    ((0.95, 0.9), (1.0, 1.0), "observer"),     # better on both
    ((1.2, 0.1), (1.0, 1.0), "observer"),      # worst ratios 1.2 (test) against 10 (check)
    ((1.05, math.nan), (1.0, math.nan), "tyre-force"),  # no check set: the test alone
])
def test_export_choice_takes_the_lowest_worst_case_ratio(observer, tyre, chosen):
    structures = Structures((fake_row(TYRE_FORCE_NOMINAL, "tyre-force", *tyre),),
                            fake_row("ga", "observer", *observer), "check", 3, 0.0)
    assert export_choice(structures).row.method == chosen
