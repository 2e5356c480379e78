"""The switched fixed-lag smoother (the damper's asymmetry carried): the loop against the
linear smoother, compiled against Python, the streaming stage (chunks, resume), the gain
file's field, a known answer on an asymmetric car and the calibration's choice."""

import json

import numpy as np
import pytest
import scipy.signal
from runtime_helpers import run_in_chunks

import road_env
from road_env import switched
from road_env.fixed_lag import FixedLagSmoother
from road_env.gainfile import GainFile, read_gain_file, write_gain_file
from road_env.plants import NonlinearQuarterCar
from road_env.runtime import StreamingRecoverer

FS = 200.0
PARAMETERS = [1.3, 3e-5, 0.05, 0.5]  # corner_hz, level, noise_std, lag_s (100 samples)
CAR = road_env.THESIS_CAR
SWITCHED = GainFile.create_kalman(CAR, "sprung", FS, PARAMETERS, rebound_compression=3.0)


def asymmetric_drive(seconds=10.0, seed=3, speed=15.0):
    """``(road, accel (2, n))`` of the thesis car with a 3:1 damper (linear spring, no bump
    stop) over ISO C, 0.05 m/s^2 noise."""
    rng = np.random.default_rng(seed)
    road = road_env.roads.iso8608_profile(rng, "C", length=speed * seconds + 1.0,
                                          spacing=speed / FS).elevation[:round(seconds * FS)]
    plant = NonlinearQuarterCar(car=CAR, sensors="both", progression_travel=np.inf,
                                bump_stop_gap=np.inf)
    accel = plant.measure(road - road[0], FS)
    return road - road[0], accel + 0.05 * rng.standard_normal(accel.shape)


@pytest.fixture(scope="module")
def drive():
    return asymmetric_drive()


def band_error(recovered, road):
    sos = scipy.signal.butter(4, [1.0, 20.0], "bandpass", fs=FS, output="sos")
    hp = road_env.HighPass()
    window = slice(round(2 * FS), road.size - round(2 * FS))
    e = scipy.signal.sosfiltfilt(sos, hp.zero_phase(recovered, FS))[window]
    t = scipy.signal.sosfiltfilt(sos, hp.zero_phase(road, FS))[window]
    return float(np.sqrt(np.sum((e - t) ** 2) / np.sum(t ** 2)))


@pytest.mark.parametrize("compiled", [True, False])
def test_the_loop_with_one_regime_is_the_linear_predictor(drive, compiled):
    if compiled and not switched.COMPILED:
        pytest.skip("road_env._quarter_car.switched not built")
    smoother = FixedLagSmoother(CAR, "sprung", FS, *PARAMETERS)
    a, b, h = smoother.switched_predictor  # both regimes the linear one
    accel = drive[1][:1, :600]
    e, road, _ = switched.run_switched(a, b, h, accel.T, np.zeros(5), compiled=compiled)
    e_lin, road_lin = smoother.innovations(accel)
    scale = np.max(np.abs(e_lin))
    np.testing.assert_allclose(e[:, 0], e_lin[0], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(road, road_lin, rtol=0, atol=1e-12 * np.max(np.abs(road_lin)))


def test_a_ratio_near_one_is_the_linear_smoother(drive):
    accel = drive[1][:1, :600]
    linear = FixedLagSmoother(CAR, "sprung", FS, *PARAMETERS).smooth(accel)
    near = FixedLagSmoother(CAR, "sprung", FS, *PARAMETERS,
                            rebound_compression=1.0 + 1e-12).smooth(accel)
    assert np.max(np.abs(linear)) > 1e-3
    np.testing.assert_allclose(near, linear, rtol=0, atol=1e-9 * np.max(np.abs(linear)))


def test_compiled_and_python_loops_agree(drive):
    if not switched.COMPILED:
        pytest.skip("road_env._quarter_car.switched not built")
    a, b, h = SWITCHED.kalman.switched_predictor
    y = drive[1][:1, :800].T
    fast = switched.run_switched(a, b, h, y, np.zeros(5), compiled=True)
    slow = switched.run_switched(a, b, h, y, np.zeros(5), compiled=False)  # Python floats
    assert not np.array_equal(a[0], a[1])
    for one, other in zip(fast, slow, strict=True):
        np.testing.assert_allclose(one, other, rtol=0, atol=1e-12 * np.max(np.abs(other)))
    # Many signals: the numpy loop over all of them at once, from several states.
    many = np.stack([y * scale for scale in (1.0, -0.5, 2.0, 0.1, 3.0)])
    states = np.random.default_rng(0).normal(scale=1e-3, size=(5, 5))
    fast = switched.run_switched(a, b, h, many, states, compiled=True)
    slow = switched.run_switched(a, b, h, many, states, compiled=False)
    assert many.shape[0] >= switched.PYTHON_SIGNALS
    for one, other in zip(fast, slow, strict=True):
        np.testing.assert_allclose(one, other, rtol=0, atol=1e-12 * np.max(np.abs(other)))


def test_it_beats_the_linear_smoother_on_an_asymmetric_damper(drive):
    road, accel = drive
    linear = FixedLagSmoother(CAR, "sprung", FS, *PARAMETERS).smooth(accel[:1])
    carried = SWITCHED.kalman.smooth(accel[:1])
    err_linear, err_switched = band_error(linear, road), band_error(carried, road)
    assert err_switched < 0.6 * err_linear, (err_switched, err_linear)


def test_stream_is_chunk_invariant_and_the_offline_smoother(drive):
    accel = drive[1][:1, :1200].T.copy()
    times = np.arange(accel.shape[0]) / FS
    whole = run_in_chunks(SWITCHED, accel, times, [])
    chunked = run_in_chunks(SWITCHED, accel, times, [1, 1, 7, 300, 1, 150])
    np.testing.assert_allclose(chunked, whole, rtol=0, atol=1e-13)
    from road_env.linear_phase import linear_phase_filter
    want = linear_phase_filter(SWITCHED.kalman.smooth(accel.T), SWITCHED.highpass, FS,
                               SWITCHED.filter.latency_samples - SWITCHED.kalman.lag_samples)
    assert np.max(np.abs(want)) > 1e-3
    np.testing.assert_allclose(whole[:, 1], want, rtol=0, atol=1e-12)


def test_save_and_resume_equals_one_run_bit_for_bit(tmp_path, drive):
    accel = drive[1][:1, :900].T.copy()
    times = np.arange(accel.shape[0]) / FS
    split = 333
    whole = run_in_chunks(SWITCHED, accel, times, [split, 1])
    first = StreamingRecoverer(SWITCHED)
    rows = [first.push(accel[:split], times[:split])]
    path = tmp_path / "state.json"
    first.save_state(path)
    second = StreamingRecoverer.from_state(SWITCHED, path)
    rows += [second.push(accel[split:split + 1], times[split:split + 1]),
             second.push(accel[split + 1:], times[split + 1:]), second.finish()]
    np.testing.assert_array_equal(np.vstack(rows), whole)


def test_gain_file_round_trip(tmp_path):
    path = tmp_path / "switched.json"
    write_gain_file(path, SWITCHED)
    data = json.loads(path.read_text())
    assert data["kalman"]["rebound_compression"] == 3.0
    back = read_gain_file(path)
    assert back.kalman.rebound_compression == 3.0 and back.kalman.is_switched
    assert back.fingerprint() == SWITCHED.fingerprint()
    assert back.with_parameters([1.0, 1e-5, 0.05, 0.2]).kalman.rebound_compression == 3.0
    linear = GainFile.create_kalman(CAR, "sprung", FS, PARAMETERS)
    assert "rebound_compression" not in linear.to_json()


@pytest.mark.parametrize(("value", "message"), [
    (0.0, "kalman.rebound_compression: must be at least 0.05"),
    (50.0, "kalman.rebound_compression: must be at most 20"),
    ("3", "kalman.rebound_compression: must be a number"),
    (True, "kalman.rebound_compression: must be a number"),
])
def test_bad_ratios_are_refused_naming_the_field(tmp_path, value, message):
    data = SWITCHED.to_dict()
    data["kalman"]["rebound_compression"] = value
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=message):
        read_gain_file(path)


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_the_smoother_refuses_a_ratio_that_is_not_positive(value):
    with pytest.raises(ValueError, match="rebound_compression must be positive and finite"):
        FixedLagSmoother(CAR, "sprung", FS, *PARAMETERS, rebound_compression=value)


@pytest.mark.slow
def test_calibrate_writes_the_switched_smoother_when_it_wins():
    from road_env.calibration import Drive, calibrate

    road, accel = asymmetric_drive(seconds=30.0, seed=5)
    start = GainFile.create(CAR, "sprung", 347.0, [1287.0], FS)
    result = calibrate(start, [Drive(accel[:1], FS, "sprung", 15.0, road, name="s")],
                       retune_budget=40, switched_budget=20)
    assert result.method == "kalman" and result.gain_file.method == "kalman"
    ratio = result.gain_file.kalman.rebound_compression
    assert 2.5 < ratio < 3.5
    notes = result.gain_file.provenance.notes
    assert "validation" in notes and "switched smoother (method kalman) is written" in notes
    test_road, test_accel = asymmetric_drive(seconds=20.0, seed=6)
    times = np.arange(test_accel.shape[1]) / FS
    errors = {}
    for name, gain_file in (("observer", calibrate(
            start, [Drive(accel[:1], FS, "sprung", 15.0, road, name="s")], retune_budget=40,
            switched_budget=0).gain_file), ("kalman", result.gain_file)):
        rows = run_in_chunks(gain_file, test_accel[:1].T.copy(), times, [])
        errors[name] = band_error(rows[:, 1], test_road)
    assert errors["kalman"] < 0.8 * errors["observer"], errors
    # A causal START (no latency) keeps the observer: the smoother's lag would add one.
    causal = GainFile.create(CAR, "sprung", 347.0, [1287.0], FS, mode="causal")
    kept = calibrate(causal, [Drive(accel[:1], FS, "sprung", 15.0, road, name="s")],
                     retune_budget=10, switched_budget=10)
    assert kept.method == "observer" and kept.gain_file.filter.latency_samples == 0


def test_the_stage_s_block_and_sample_paths_are_the_offline_smoother(drive):
    from road_env.runtime.stages import build_stage

    accel = drive[1][:1, :500].T.copy()
    lag = SWITCHED.kalman.lag_samples
    block = build_stage(SWITCHED, SWITCHED.parameters)
    single = build_stage(SWITCHED, SWITCHED.parameters)
    last = accel[-1].tolist()
    out_block = np.concatenate([block.process(accel[:123]), block.process(accel[123:]),
                                block.flush(last)])
    out_single = np.concatenate([[single.step(row) for row in accel.tolist()],
                                 single.flush(last)])
    want = SWITCHED.kalman.smooth(accel.T)
    assert np.max(np.abs(want)) > 1e-3
    np.testing.assert_array_equal(out_block[:lag], 0.0)
    np.testing.assert_allclose(out_block[lag:], want, rtol=0, atol=1e-13)
    np.testing.assert_allclose(out_single, out_block, rtol=0, atol=1e-13)
