"""Tyre-force gain files and their streaming recovery: offline equality, chunks, resume, CLI."""

import json

import numpy as np
import pytest
import scipy.signal
from hypothesis import given
from hypothesis import strategies as st
from runtime_helpers import run_in_chunks

import road_env
from road_env.gainfile import GainFile, read_gain_file, write_gain_file
from road_env.linear_phase import linear_phase_filter
from road_env.runtime import StreamingRecoverer
from road_env.runtime.cli import main
from road_env.tyre_force import TyreForceRecovery
from tests import test_runtime_properties as properties

FS = 200.0
RECOVERY = TyreForceRecovery((0.0031, 0.00036), leak=0.05)
GAIN_FILES = {
    "linear-phase": GainFile.create_tyre_force(road_env.THESIS_CAR, FS, RECOVERY),
    "causal": GainFile.create_tyre_force(road_env.THESIS_CAR, FS, RECOVERY, mode="causal"),
}


@pytest.fixture(scope="module")
def drive():
    """10 s of both accelerations at 200 Hz (noisy, off-nominal car)."""
    road_set = road_env.draw_road_set(np.random.default_rng(21), 1, duration=10.0, fs=FS)
    accel = road_set.measured[0].T.copy()
    return accel, np.arange(accel.shape[0]) / FS


@pytest.mark.parametrize("name", ["linear-phase", "causal"])
def test_stream_equals_the_offline_recovery_after_the_filter(drive, name):
    gain_file = GAIN_FILES[name]
    accel, times = drive
    rows = run_in_chunks(gain_file, accel, times, [1, 1, 500, 1, 333] * 3)
    recovered = RECOVERY.recover(accel.T, FS)
    if name == "causal":
        expected = scipy.signal.sosfilt(gain_file.highpass.sos(FS), recovered)
    else:
        expected = linear_phase_filter(recovered, gain_file.highpass, FS,
                                       gain_file.filter.latency_samples)
    np.testing.assert_array_equal(rows[:, 0], times)  # each row at its road sample's time
    np.testing.assert_allclose(rows[:, 1], expected, rtol=0, atol=1e-13)
    assert np.max(np.abs(expected)) > 1e-3


@pytest.mark.parametrize("name", ["linear-phase", "causal"])
@pytest.mark.parametrize("sizes", [[1] * 50, [7, 1, 1200, 3], [999, 1000]])
def test_output_does_not_depend_on_chunking(drive, name, sizes):
    accel, times = drive
    whole = run_in_chunks(GAIN_FILES[name], accel, times, [])
    chunked = run_in_chunks(GAIN_FILES[name], accel, times, sizes)
    assert chunked.shape == whole.shape == (len(times), 2)
    # Same to rounding: one sample at a time runs plain float arithmetic, blocks a
    # block recursion (as for the observer).
    np.testing.assert_allclose(chunked, whole, rtol=0, atol=1e-13)
    repeat = run_in_chunks(GAIN_FILES[name], accel, times, sizes)
    np.testing.assert_array_equal(repeat, chunked)


@pytest.mark.parametrize(("name", "split"), [("linear-phase", 700), ("causal", 31)])
def test_save_and_resume_equals_one_run_bit_for_bit(tmp_path, drive, name, split):
    gain_file = GAIN_FILES[name]
    accel, times = drive
    whole = run_in_chunks(gain_file, accel, times, [split, 1])
    first = StreamingRecoverer(gain_file)
    rows = [first.push(accel[:split], times[:split])]
    path = tmp_path / "state.json"
    first.save_state(path)
    assert json.loads(path.read_text())["gains"] == RECOVERY.parameters.tolist()
    second = StreamingRecoverer.from_state(gain_file, path)
    rows += [second.push(accel[split:split + 1], times[split:split + 1]),
             second.push(accel[split + 1:], times[split + 1:]), second.finish()]
    np.testing.assert_array_equal(np.vstack(rows), whole)
    observer_file = GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS)
    with pytest.raises(ValueError, match="another gain file"):
        StreamingRecoverer.from_state(observer_file, path)


def test_gain_file_round_trip_and_the_method_field(tmp_path):
    path = tmp_path / "tyre.json"
    write_gain_file(path, GAIN_FILES["linear-phase"])
    data = json.loads(path.read_text())
    assert data["method"] == "tyre-force"
    assert data["tyre_force"] == {"a": 0.0031, "b": 0.00036, "leak": 0.05}
    assert "G" not in data and "H" not in data and "policy" not in data
    back = read_gain_file(path)
    assert back.method == "tyre-force" and back.G is None and back.policy is None
    np.testing.assert_array_equal(back.parameters, RECOVERY.parameters)
    assert back.fingerprint() == GAIN_FILES["linear-phase"].fingerprint()
    assert back.with_parameters([0.003, 0.0003, 0.02]).tyre_force.a == 0.003
    with pytest.raises(ValueError, match="no observer"):
        back.observer()
    # Observer files: written as before (no method field), read with or without one.
    observer = GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS).to_dict()
    assert "method" not in observer
    assert GainFile.from_dict(observer).method == "observer"
    assert GainFile.from_dict({**observer, "method": "observer"}).G == 1.0


@pytest.mark.parametrize(("change", "message"), [
    ({"method": "unknown"}, "method: must be one of"),
    ({"sensors": "sprung"}, "sensors: the tyre-force recovery needs both"),
    ({"tyre_force": {"a": 0.003, "b": 0.0003, "leak": 0.0}}, "tyre_force.leak: must be at least"),
    ({"tyre_force": {"a": -1.0, "b": 0.0003, "leak": 0.01}}, "tyre_force.a: must be at least"),
    ({"tyre_force": {"a": 0.003, "b": 0.0003}}, "tyre_force: missing field"),
    ({"tyre_force": {"a": 0.003, "b": 50.0, "leak": 0.01}}, "tyre_force.b: must be at most"),
    ({"G": 1.0}, "unknown field"),
])
def test_bad_tyre_force_files_are_refused_naming_the_field(tmp_path, change, message):
    data = {**GAIN_FILES["causal"].to_dict(), **change}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=message):
        read_gain_file(path)
    observer = GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS).to_dict()
    with pytest.raises(ValueError, match=r"unknown field.*tyre_force"):
        GainFile.from_dict({**observer, "tyre_force": {"a": 1, "b": 1, "leak": 1}})


def test_cli_runs_a_tyre_force_gain_file(tmp_path, capsys, drive):
    accel, times = drive
    gains, source, sink = tmp_path / "g.json", tmp_path / "in.csv", tmp_path / "out.csv"
    write_gain_file(gains, GAIN_FILES["linear-phase"])
    source.write_text("time,sprung_accel,unsprung_accel\n" + "".join(
        f"{t!r},{s!r},{u!r}\n" for t, (s, u) in zip(times.tolist(), accel.tolist(),
                                                    strict=True)))
    assert main(["--gains", str(gains), "--input", str(source), "--output", str(sink)]) == 0
    lines = sink.read_text().splitlines()
    assert lines[0] == "time,road"
    out = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_array_equal(out, run_in_chunks(GAIN_FILES["linear-phase"], accel, times, []))
    assert f"{len(times)} samples in, {len(times)} rows out" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["linear-phase", "causal"])
def test_a_biased_accelerometer_does_not_make_the_stream_drift(name):
    # 10 minutes of a constant 0.05 m/s^2 bias on both accelerometers: the leaky
    # integrator settles at bias / leak^2 (20 m for leak 0.05 1/s, time constant 20 s) and
    # the high-pass removes that constant, so the road returns to zero (the start-up
    # transient of the step in bias decays); a pure double integrator would be at 9 km and
    # growing.
    gain_file = GAIN_FILES[name]
    n = round(600 * FS)
    recoverer = StreamingRecoverer(gain_file)
    rows = np.vstack([recoverer.push(np.full((n, 2), 0.05)), recoverer.finish()])
    physical = RECOVERY.integrator(FS).physical_state(recoverer._xi, 0.05)
    np.testing.assert_allclose(physical, [0.05 / 0.05 ** 2, 0.0], atol=1e-6)
    assert np.max(np.abs(rows[rows[:, 0] > 300.0, 1])) < 1e-8
    assert np.max(np.abs(rows[rows[:, 0] > 590.0, 1])) < 1e-11  # and still decaying
    assert np.max(np.abs(rows[:, 1])) < 2e-3  # the transient: about a millimetre


# Hostile edits of a tyre-force gain file and of its runtime state: every one is refused
# with a message naming the file, or runs to finite rows (the properties issue 13 checks
# for observer files, on the tyre-force layout).
TYRE_FILE = GainFile.create_tyre_force(road_env.THESIS_CAR, properties.FS, RECOVERY,
                                       latency_samples=40)


@properties.FAST
@given(path=st.sampled_from(list(properties._paths(TYRE_FILE.to_dict()))[1:]),
       value=properties.json_values)
def test_hostile_tyre_force_gain_files(tmp_path_factory, path, value):
    properties.check_hostile_gain_file(tmp_path_factory, TYRE_FILE, path, value)


def _tyre_state() -> dict:
    recoverer = StreamingRecoverer(TYRE_FILE, on_bad="hold")
    recoverer.push(properties.ACCEL[:100], properties.TIMES[:100])
    return recoverer.state_dict()


TYRE_STATE = _tyre_state()


@properties.FAST
@given(path=st.sampled_from(list(properties._paths(TYRE_STATE))[1:]),
       value=properties.state_values)
def test_hostile_tyre_force_states(tmp_path_factory, path, value):
    properties.check_hostile_state(tmp_path_factory, TYRE_FILE, TYRE_STATE, path, value)
