"""Kalman gain files and their streaming stage: offline equality, chunks, resume, latency,
the round trip and bad files."""

import json

import numpy as np
import pytest
import scipy.signal
from hypothesis import given
from hypothesis import strategies as st
from runtime_helpers import run_in_chunks

import road_env
from road_env.gainfile import GainFile, read_gain_file, write_gain_file
from road_env.linear_phase import default_latency, linear_phase_filter
from road_env.runtime import StreamingRecoverer
from road_env.runtime.cli import main
from tests import test_runtime_properties as properties

FS = 200.0
PARAMETERS = [3.0, 7e-4, 0.037, 0.5]  # corner_hz, level, noise_std, lag_s (100 samples)
GAIN_FILES = {
    "linear-phase": GainFile.create_kalman(road_env.THESIS_CAR, "sprung", FS, PARAMETERS),
    "causal": GainFile.create_kalman(road_env.THESIS_CAR, "sprung", FS, PARAMETERS,
                                     mode="causal"),
    "both": GainFile.create_kalman(road_env.THESIS_CAR, "both", FS, PARAMETERS),
}


@pytest.fixture(scope="module")
def drive():
    """8 s of both accelerations at 200 Hz (noisy, off-nominal car)."""
    road_set = road_env.draw_road_set(np.random.default_rng(21), 1, duration=8.0, fs=FS)
    accel = road_set.measured[0].T.copy()
    return accel, np.arange(accel.shape[0]) / FS


def columns(name, accel):
    return accel if name == "both" else accel[:, :1]


def expected(gain_file, accel):
    """The offline computation: the fixed-lag smoother, then the runtime's high-pass of
    the latency the lag leaves."""
    recovered = gain_file.kalman.smooth(accel.T)
    if gain_file.filter.mode == "causal":
        return scipy.signal.sosfilt(gain_file.highpass.sos(FS), recovered)
    lag = gain_file.kalman.lag_samples
    return linear_phase_filter(recovered, gain_file.highpass, FS,
                               gain_file.filter.latency_samples - lag)


@pytest.mark.parametrize("name", sorted(GAIN_FILES))
def test_stream_equals_the_offline_smoother_after_the_filter(drive, name):
    gain_file = GAIN_FILES[name]
    accel, times = drive
    accel = columns(name, accel)
    rows = run_in_chunks(gain_file, accel, times, [1, 1, 500, 1, 333] * 2)
    want = expected(gain_file, accel)
    np.testing.assert_array_equal(rows[:, 0], times)
    np.testing.assert_allclose(rows[:, 1], want, rtol=0, atol=1e-13)
    assert np.max(np.abs(want)) > 1e-3


def test_latency_is_the_high_pass_s_the_lag_inside_it():
    linear = GAIN_FILES["linear-phase"]
    assert linear.filter.latency_samples == default_latency(linear.highpass, FS)
    assert linear.kalman.lag_samples == 100
    assert StreamingRecoverer(linear).latency_samples == linear.filter.latency_samples
    assert StreamingRecoverer(GAIN_FILES["causal"]).latency_samples == 100


@pytest.mark.parametrize("name", ["linear-phase", "causal"])
@pytest.mark.parametrize("sizes", [[1] * 150, [7, 1, 1200, 3], [99, 100]])
def test_output_does_not_depend_on_chunking(drive, name, sizes):
    accel, times = drive
    accel = columns(name, accel)
    whole = run_in_chunks(GAIN_FILES[name], accel, times, [])
    chunked = run_in_chunks(GAIN_FILES[name], accel, times, sizes)
    assert chunked.shape == whole.shape == (len(times), 2)
    np.testing.assert_allclose(chunked, whole, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(run_in_chunks(GAIN_FILES[name], accel, times, sizes), chunked)


@pytest.mark.parametrize(("name", "split"), [("linear-phase", 700), ("causal", 31),
                                             ("both", 50)])
def test_save_and_resume_equals_one_run_bit_for_bit(tmp_path, drive, name, split):
    gain_file = GAIN_FILES[name]
    accel, times = drive
    accel = columns(name, accel)
    whole = run_in_chunks(gain_file, accel, times, [split, 1])
    first = StreamingRecoverer(gain_file)
    rows = [first.push(accel[:split], times[:split])]
    path = tmp_path / "state.json"
    first.save_state(path)
    assert json.loads(path.read_text())["gains"] == PARAMETERS
    second = StreamingRecoverer.from_state(gain_file, path)
    rows += [second.push(accel[split:split + 1], times[split:split + 1]),
             second.push(accel[split + 1:], times[split + 1:]), second.finish()]
    np.testing.assert_array_equal(np.vstack(rows), whole)


def test_a_stream_shorter_than_the_lag(drive):
    accel, times = drive
    accel = accel[:40, :1]
    rows = run_in_chunks(GAIN_FILES["causal"], accel, times[:40], [3])
    np.testing.assert_array_equal(rows[:, 0], times[:40])
    np.testing.assert_allclose(rows[:, 1], expected(GAIN_FILES["causal"], accel), rtol=0,
                               atol=1e-14)


def test_gain_file_round_trip(tmp_path):
    path = tmp_path / "kalman.json"
    write_gain_file(path, GAIN_FILES["linear-phase"])
    data = json.loads(path.read_text())
    assert data["method"] == "kalman"
    assert data["kalman"] == dict(zip(("corner_hz", "level", "noise_std", "lag_s"), PARAMETERS,
                                      strict=True))
    assert "G" not in data and "H" not in data and "policy" not in data
    back = read_gain_file(path)
    assert back.method == "kalman" and back.G is None and back.policy is None
    np.testing.assert_array_equal(back.parameters, PARAMETERS)
    assert back.fingerprint() == GAIN_FILES["linear-phase"].fingerprint()
    assert back.with_parameters([1.0, 1e-3, 0.02, 1.0]).kalman.lag_samples == 200


@pytest.mark.parametrize(("change", "message"), [
    ({"kalman": {**dict.fromkeys(("corner_hz", "level", "noise_std"), 1.0), "lag_s": 30.0}},
     "leaves the linear-phase high-pass no taps after the lag of 6000 samples"),
    ({"kalman": {"corner_hz": 1.0, "level": 1e-3, "noise_std": 0.0, "lag_s": 1.0}},
     "kalman.noise_std: must be at least"),
    ({"kalman": {"corner_hz": 150.0, "level": 1e-3, "noise_std": 0.02, "lag_s": 1.0}},
     "kalman.corner_hz: 150.0 Hz must be below the Nyquist"),
    ({"kalman": {"corner_hz": 1.0, "level": 1e-3, "noise_std": 0.02}}, "kalman: missing field"),
    ({"kalman": {"corner_hz": 1.0, "level": "x", "noise_std": 0.02, "lag_s": 1.0}},
     "kalman.level"),
    ({"filter": {"mode": "causal", "latency_samples": 0}},
     "a causal kalman file's latency is its lag"),
    ({"G": 1.0}, "unknown field"),
])
def test_bad_kalman_files_are_refused_naming_the_field(tmp_path, change, message):
    data = {**GAIN_FILES["linear-phase"].to_dict(), **change}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=message):
        read_gain_file(path)


def test_cli_runs_a_kalman_gain_file(tmp_path, capsys, drive):
    accel, times = drive
    accel = accel[:, :1]
    gains, source, sink = tmp_path / "g.json", tmp_path / "in.csv", tmp_path / "out.csv"
    write_gain_file(gains, GAIN_FILES["linear-phase"])
    source.write_text("time,sprung_accel\n" + "".join(
        f"{t!r},{s!r}\n" for t, (s,) in zip(times.tolist(), accel.tolist(), strict=True)))
    assert main(["--gains", str(gains), "--input", str(source), "--output", str(sink)]) == 0
    lines = sink.read_text().splitlines()
    out = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_array_equal(out, run_in_chunks(GAIN_FILES["linear-phase"], accel, times, []))
    assert f"{len(times)} samples in, {len(times)} rows out" in capsys.readouterr().err


# Hostile edits of a kalman gain file and of its runtime state: refused with a message
# naming the file, or run to finite rows (the properties issue 13 checks).
KALMAN_FILE = GainFile.create_kalman(road_env.THESIS_CAR, "both", properties.FS,
                                     [3.0, 7e-4, 0.037, 0.05], latency_samples=40)


@properties.FAST
@given(path=st.sampled_from(list(properties._paths(KALMAN_FILE.to_dict()))[1:]),
       value=properties.json_values)
def test_hostile_kalman_gain_files(tmp_path_factory, path, value):
    properties.check_hostile_gain_file(tmp_path_factory, KALMAN_FILE, path, value)


def _kalman_state() -> dict:
    recoverer = StreamingRecoverer(KALMAN_FILE, on_bad="hold")
    recoverer.push(properties.ACCEL[:100], properties.TIMES[:100])
    return recoverer.state_dict()


KALMAN_STATE = _kalman_state()


@properties.FAST
@given(path=st.sampled_from(list(properties._paths(KALMAN_STATE))[1:]),
       value=properties.state_values)
def test_hostile_kalman_states(tmp_path_factory, path, value):
    properties.check_hostile_state(tmp_path_factory, KALMAN_FILE, KALMAN_STATE, path, value)
