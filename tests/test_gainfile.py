"""Gain files: round trip, atomic writes, and every kind of bad file."""

import json
import os

import numpy as np
import pytest

import road_env
from road_env.features import FeatureSpec
from road_env.gainfile import (
    GAIN_FILE_FORMAT,
    GainFile,
    Provenance,
    read_gain_file,
    write_gain_file,
)
from road_env.gains import GainBounds
from road_env.policy import DenseLayer, MLPPolicy


def small_policy(sensors: str = "both", seed: int = 0) -> MLPPolicy:
    rng = np.random.default_rng(seed)
    bounds = GainBounds(sensors, g_range=(0.3, 3.0), h_range=(1.0, 60.0))
    spec = FeatureSpec()
    n_in = spec.size(len(road_env.sensor_names(sensors)), bounds.dimension)
    return MLPPolicy(
        features=spec, bounds=bounds,
        layers=(DenseLayer(rng.normal(0, 0.6, (8, n_in)), rng.normal(0, 0.2, 8), "tanh"),
                DenseLayer(rng.normal(0, 0.8, (bounds.dimension, 8)),
                           rng.normal(0, 0.2, bounds.dimension), "identity")),
        input_mean=rng.normal(0, 0.1, n_in), input_std=rng.uniform(0.5, 2.0, n_in),
        window_s=0.5, output="tanh", input_clip=10.0)


@pytest.fixture
def gain_file() -> GainFile:
    return GainFile.create(
        road_env.THESIS_CAR, "both", 1.25, [3.5, 27.0], 500.0,
        provenance=Provenance(optimiser="cma (popsize 16)", heldout_penalty=0.0123,
                              heldout_relative_rms=0.111, heldout_roads=16, seed=42))


def test_round_trip_is_exact(tmp_path, gain_file):
    path = tmp_path / "gains.json"
    write_gain_file(path, gain_file)
    back = read_gain_file(path)
    assert back.to_dict() == gain_file.to_dict()
    assert back.fingerprint() == gain_file.fingerprint()
    assert back.G == 1.25 and back.H == (3.5, 27.0)
    assert back.car == road_env.THESIS_CAR
    data = json.loads(path.read_text())
    assert data["format"] == GAIN_FILE_FORMAT and data["version"] == 1
    assert data["filter"] == {"mode": "linear-phase", "latency_samples": 2838}
    assert data["provenance"]["package_version"] == road_env.__version__
    assert data["provenance"]["created_utc"].endswith("Z")


def test_round_trip_with_policy_and_causal_mode(tmp_path):
    policy = small_policy("unsprung")
    gain_file = GainFile.create(road_env.GOLDEN_CAR, "unsprung", 2.0, [40.0], 1000.0,
                                mode="causal", policy=policy)
    path = tmp_path / "adaptive.json"
    write_gain_file(path, gain_file)
    back = read_gain_file(path)
    assert back.to_dict() == gain_file.to_dict()
    assert back.filter.latency_samples == 0
    features = np.random.default_rng(1).normal(size=policy.n_inputs)
    np.testing.assert_array_equal(back.policy.gains(features), policy.gains(features))


def test_write_is_atomic(tmp_path, gain_file, monkeypatch):
    path = tmp_path / "gains.json"
    write_gain_file(path, gain_file)
    before = path.read_text()

    def crash(*args):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="disk gone"):
        write_gain_file(path, gain_file.with_gains(2.0, [1.0, 2.0]))
    assert path.read_text() == before  # the old file is whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gains.json"]  # no temp left


def _set(data, dotted, value):
    *parents, last = dotted.split(".")
    for name in parents:
        data = data[int(name)] if name.isdigit() else data[name]
    if value is _DELETE:
        del data[last]
    else:
        data[int(last) if last.isdigit() else last] = value


_DELETE = object()

BAD_FILES = [
    # (change, value, message fragment)
    ("format", "road-env-gain", "format: unknown format"),
    ("version", 2, "version: unsupported version 2"),
    ("version", True, "version: unsupported version"),
    ("G", _DELETE, "missing field(s) 'G'"),
    ("car.cs", _DELETE, "car: missing field(s) 'cs'"),
    ("colour", "blue", "unknown field(s) 'colour'"),
    ("provenance.comment", "hi", "provenance: unknown field(s) 'comment'"),
    ("G", "1.0", "G: must be a number"),
    ("G", True, "G: must be a number"),
    ("G", -1.0, "G: must be at least 1e-09, got -1.0"),
    ("G", 1e300, "G: must be at most 1e+06"),
    ("H", [1e308, 1e308], "H[0]: must be at most 1e+06, got 1e+308"),
    ("sample_rate_hz", 1e12, "sample_rate_hz: must be at most 1e+06"),
    ("highpass.cutoff_hz", 1e-9, "highpass.cutoff_hz: 1e-09 Hz is below 1e-05 of sample_rate_hz"),
    ("highpass.order", 13, "highpass.order: must be at most 12"),
    ("car.kt", 1e300, "car.kt: must be at most 1e+10"),
    ("H", [3.0], "H: sensor set 'both' needs 2 gain(s)"),
    ("H", [3.0, "x"], "H[1]: must be a number"),
    ("H", [3.0, -50.0], "unstable"),
    ("sensors", "roof", "sensors: must be one of"),
    ("sample_rate_hz", 0.9, "sample_rate_hz: must be at least 1, got 0.9"),
    ("sample_rate_hz", 1.0, "highpass.cutoff_hz: 0.5 Hz must be below the Nyquist"),
    ("car.ms", 0, "car.ms: must be at least 0.001"),
    ("highpass.order", 4.0, "highpass.order: must be an integer"),
    ("filter.mode", "zero-phase", "filter.mode: must be one of"),
    ("filter.latency_samples", 0, "filter.latency_samples: linear-phase needs"),
    ("filter.latency_samples", 2.5, "filter.latency_samples: must be an integer"),
    ("provenance.seed", 1.5, "provenance.seed: must be an integer"),
    ("provenance.created_utc", "yesterday", "provenance.created_utc: must be UTC"),
    ("provenance.heldout_penalty", -1, "provenance.heldout_penalty: must be at least 0"),
    ("policy", [], "policy: must be an object"),
]


@pytest.mark.parametrize(("field", "value", "message"), BAD_FILES,
                         ids=[f"{f}={v!r}"[:40] for f, v, _ in BAD_FILES])
def test_bad_files_are_refused_naming_file_and_field(tmp_path, gain_file, field, value,
                                                     message):
    data = gain_file.to_dict()
    _set(data, field, value)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError) as error:
        read_gain_file(path)
    assert str(error.value).startswith(f"{path}: ")
    assert message in str(error.value)


@pytest.mark.parametrize(("text", "message"), [
    ("{not json", "not valid JSON"),
    ('{"G": NaN}', "non-finite number NaN"),
    ('{"G": Infinity}', "non-finite number Infinity"),
    ("[]", "gain file: must be an object"),
])
def test_unparsable_files(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_gain_file(path)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace('"G": 1.25', '"G": 1' + "0" * 5000), "G: must be a number, got an "
     "integer of 5001 digits"),
    (lambda t: t.replace('"G": 1.25', '"G": 1.25, "G": 2.5'), "duplicate key 'G'"),
    (lambda t: t.replace('"policy": null', '"policy": ' + "[" * 2000 + "]" * 2000),
     "nested 2001 levels deep, more than the limit of 16"),
    (lambda t: t.replace('"notes": ""', '"notes": "' + "x" * 17_000_000 + '"'),
     "larger than the limit of 16,000,000 bytes"),
    (lambda t: t.replace('"notes": ""', '"notes": 12345678901234567890123'),
     "provenance.notes: must be a string, got an integer of 23 digits"),
])
def test_hostile_json_is_refused_naming_the_file(tmp_path, gain_file, edit, message):
    path = tmp_path / "bad.json"
    path.write_text(edit(gain_file.to_json()))
    with pytest.raises(ValueError) as error:
        read_gain_file(path)
    assert str(error.value).startswith(f"{path}: ")
    assert message in str(error.value)


def test_byte_order_mark_is_read(tmp_path, gain_file):
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + gain_file.to_json().encode())
    assert read_gain_file(path).to_dict() == gain_file.to_dict()


def test_write_honours_the_umask_and_keeps_a_mode(tmp_path, gain_file):
    old = os.umask(0o027)
    try:
        path = tmp_path / "gains.json"
        write_gain_file(path, gain_file)
        assert path.stat().st_mode & 0o777 == 0o640
        path.chmod(0o604)
        write_gain_file(path, gain_file)  # replacing keeps the file's own mode
        assert path.stat().st_mode & 0o777 == 0o604
    finally:
        os.umask(old)


def test_overflowing_number_is_non_finite(tmp_path, gain_file):
    text = gain_file.to_json().replace('"G": 1.25', '"G": 1e999')
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match="G: must be finite"):
        read_gain_file(path)


def test_discrete_poles_are_checked_too(gain_file):
    from road_env.gainfile import check_stable

    observer = gain_file.observer()
    check_stable(observer, 500.0, "G, H")  # a good observer passes
    continuous = observer.to_control()
    with pytest.raises(ValueError, match=r"G, H: the observer with .* is unstable"):
        observer.poles = np.array([0.1 + 0j])  # override the cached poles
        check_stable(observer, 500.0, "G, H")
    # Continuous poles that claim stability do not hide an unstable discretisation.
    observer.poles = np.array([-1.0 + 0j])
    a, b, c, d = observer.matrices
    observer.matrices = (a + 5.0 * np.eye(a.shape[0]), b, c, d)
    with pytest.raises(ValueError, match=r"discretised at 500\.0 Hz is unstable"):
        check_stable(observer, 500.0, "G, H")
    assert continuous.nstates == a.shape[0]


POLICY_CHANGES = [
    ("policy.kind", "lstm", "policy.kind: must be one of"),
    ("policy.layers.0.activation", "sigmoid", "policy.layers[0].activation: must be one of"),
    ("policy.layers.0.bias", [0.0], "policy.layers[0].bias: must have 8 entries"),
    ("policy.layers.1.weights", [[1.0] * 7] * 3, "layers[1] takes 7 inputs, expected 8"),
    ("policy.input_std", [1.0] * 3, "input_mean and input_std must have 10 entries"),
    ("policy.window_s", 0.001, "policy.window_s: 0.001 s is under 2 samples"),
    ("policy.window_s", 1e5, "policy.window_s: 100000.0 s is over 4194304 samples"),
    ("policy.bounds.h_range", [1.0, 1e300], "policy.bounds.h_range: [1.0, 1e+300] must lie"),
    ("policy.output", "softmax", "policy.output: must be one of"),
    ("policy.features.version", 99, "feature version 99"),
    ("policy.bounds.g_range", [3.0, 1.0], "policy.bounds: GainBounds.g_range"),
    ("policy.input_mean", _DELETE, "policy: missing field(s) 'input_mean'"),
]


@pytest.mark.parametrize(("field", "value", "message"), POLICY_CHANGES,
                         ids=[f for f, _, _ in POLICY_CHANGES])
def test_bad_policies_are_refused(tmp_path, gain_file, field, value, message):
    data = GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], 500.0,
                           policy=small_policy()).to_dict()
    _set(data, field, value)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError) as error:
        read_gain_file(path)
    assert message in str(error.value)
    assert str(error.value).startswith(str(path))


def test_policy_of_another_sensor_set_is_refused(tmp_path):
    data = GainFile.create(road_env.THESIS_CAR, "sprung", 1.0, [3.0], 500.0,
                           policy=small_policy("sprung")).to_dict()
    data["sensors"], data["H"] = "both", [3.0, 30.0]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"policy\.bounds\.sensors: 'sprung' does not match"):
        read_gain_file(path)


def test_reading_never_unpickles(tmp_path):
    import pickle

    path = tmp_path / "evil.json"
    path.write_bytes(pickle.dumps({"format": GAIN_FILE_FORMAT}))
    with pytest.raises(ValueError, match=str(path)):
        read_gain_file(path)


def test_construction_validates_like_reading():
    with pytest.raises(ValueError, match="H: sensor set 'sprung' needs 1"):
        GainFile.create(road_env.THESIS_CAR, "sprung", 1.0, [1.0, 2.0], 500.0)
