"""The streaming recoverer: equal to the offline simulation, chunk-independent, resumable."""

import json

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import road_env
from road_env.features import window_features
from road_env.gainfile import GainFile
from road_env.linear_phase import linear_phase_filter
from road_env.runtime import BadSampleError, StreamingRecoverer
from tests.test_gainfile import small_policy

FS = 200.0


@pytest.fixture(scope="module")
def drive():
    """12 s of both accelerations at 200 Hz (noisy, off-nominal car), and a speed."""
    road_set = road_env.draw_road_set(np.random.default_rng(11), 1, duration=12.0, fs=FS)
    measured = road_set.measured[0]
    n = measured.shape[1]
    speed = 15.0 + 5.0 * np.sin(np.arange(n) / FS)
    return measured.T.copy(), np.arange(n) / FS, speed


GAIN_FILES = {
    "linear-phase": GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS),
    "causal": GainFile.create(road_env.THESIS_CAR, "both", 0.7, [8.0, 12.0], FS, mode="causal"),
    "adaptive": GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS,
                                latency_samples=150, policy=small_policy()),
    "adaptive-causal": GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS,
                                       mode="causal", policy=small_policy(seed=5)),
    "sprung": GainFile.create(road_env.THESIS_CAR, "sprung", 2.0, [5.0], FS,
                              latency_samples=40),
}


def run(gain_file, accel, times, speed, sizes=None, **options):
    """Rows of one recoverer fed in chunks of ``sizes`` (all at once by default), finished."""
    recoverer = StreamingRecoverer(gain_file, **options)
    sizes = [len(times)] if sizes is None else sizes
    pieces, start = [], 0
    for size in sizes:
        stop = min(start + size, len(times))
        pieces.append(recoverer.push(accel[start:stop], times[start:stop], speed[start:stop]))
        start = stop
    if start < len(times):
        pieces.append(recoverer.push(accel[start:], times[start:], speed[start:]))
    pieces.append(recoverer.finish())
    return np.vstack(pieces), recoverer


def columns(gain_file, accel):
    return accel if gain_file.sensors == "both" else accel[:, :1]


@pytest.mark.parametrize("name", ["linear-phase", "causal", "sprung"])
def test_equals_offline_observer_and_filter(drive, name):
    gain_file = GAIN_FILES[name]
    accel, times, speed = drive
    accel = columns(gain_file, accel)
    rows, recoverer = run(gain_file, accel, times, speed, sizes=[1, 1, 700, 1, 333] * 5)
    # Offline: RecoveryObserver.recover from rest, then the same filter applied offline.
    recovered = gain_file.observer().recover(accel.T, FS)
    if gain_file.filter.mode == "causal":
        expected = scipy.signal.sosfilt(gain_file.highpass.sos(FS), recovered)
    else:
        expected = linear_phase_filter(recovered, gain_file.highpass, FS,
                                       gain_file.filter.latency_samples)
    np.testing.assert_array_equal(rows[:, 0], times)  # each row at its road sample's time
    np.testing.assert_allclose(rows[:, 1], expected, rtol=0, atol=1e-13)
    assert np.max(np.abs(expected)) > 1e-3  # a real signal
    assert recoverer.n_rows == recoverer.n_samples == len(times)


def test_linear_phase_rows_lag_by_the_latency(drive):
    gain_file = GAIN_FILES["linear-phase"]
    accel, times, _speed = drive
    latency = gain_file.filter.latency_samples
    recoverer = StreamingRecoverer(gain_file)
    assert recoverer.latency_s == latency / FS
    first = recoverer.push(accel[:latency], times[:latency])
    assert first.shape == (0, 2)  # nothing is complete yet
    second = recoverer.push(accel[latency:latency + 10], times[latency:latency + 10])
    np.testing.assert_array_equal(second[:, 0], times[:10])


def test_adaptive_gains_equal_piecewise_forced_response(drive):
    """The switch keeps the physical state: python-control, window by window, agrees."""
    gain_file = GAIN_FILES["adaptive-causal"]
    policy = gain_file.policy
    accel, times, speed = drive
    rows, recoverer = run(gain_file, accel, times, speed, sizes=[37, 1, 1, 250] * 10)
    window = round(policy.window_s * FS)
    n = len(times)
    gains = np.array([gain_file.G, *gain_file.H])
    state = np.zeros(5)
    recovered = np.empty(n)
    used = []
    for start in range(0, n, window):
        stop = min(start + window, n)
        used.append(gains)
        system = road_env.RecoveryObserver(gain_file.model, gains[0], gains[1:]).to_control()
        end = min(stop + 1, n)  # to the next window's first sample, where gains change
        response = control.forced_response(system, times[start:end], accel[start:end].T,
                                           X0=state, return_x=True)
        recovered[start:stop] = np.atleast_2d(response.outputs)[0, :stop - start]
        state = response.states[:, -1]
        if stop - start == window:
            features = window_features(policy.features, accel[start:stop].T, FS,
                                       float(np.mean(speed[start:stop])),
                                       policy.bounds.to_unit(gains))
            gains = policy.gains(features)
    expected = scipy.signal.sosfilt(gain_file.highpass.sos(FS), recovered)
    assert len({tuple(g) for g in used}) > 5  # the gains really change
    # The last decision waits for a sample that never comes: pending, not applied.
    assert recoverer.switches == n // window - 1 and recoverer.rejected_switches == 0
    np.testing.assert_allclose(rows[:, 1], expected, rtol=0,
                               atol=1e-9 * np.max(np.abs(expected)))
    np.testing.assert_allclose(recoverer.gains, gains, rtol=1e-15)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.data_too_large])
@given(name=st.sampled_from(["linear-phase", "causal", "adaptive", "sprung"]),
       sizes=st.lists(st.one_of(st.just(1), st.integers(1, 40), st.integers(40, 2400)),
                      min_size=1, max_size=60))
def test_output_does_not_depend_on_chunking(drive, name, sizes):
    gain_file = GAIN_FILES[name]
    accel, times, speed = drive
    accel = columns(gain_file, accel)
    whole, _ = run(gain_file, accel, times, speed)
    chunked, _ = run(gain_file, accel, times, speed, sizes=sizes)
    assert chunked.shape == whole.shape == (len(times), 2)
    np.testing.assert_allclose(chunked, whole, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("name", "split"), [("linear-phase", 700), ("adaptive", 1000),
                                             ("adaptive-causal", 1234), ("sprung", 10)])
def test_restore_and_continue_equals_one_run(tmp_path, drive, name, split):
    gain_file = GAIN_FILES[name]
    accel, times, speed = drive
    accel = columns(gain_file, accel)
    sizes = [split, 1, len(times)]
    whole, _ = run(gain_file, accel, times, speed, sizes=sizes, on_bad="hold")
    first = StreamingRecoverer(gain_file, on_bad="hold")
    rows = [first.push(accel[:split], times[:split], speed[:split])]
    path = tmp_path / "state.json"
    first.save_state(path)
    assert json.loads(path.read_text())["format"] == "road-env-runtime-state"
    del first
    second = StreamingRecoverer.from_state(gain_file, path)
    assert second.on_bad == "hold"
    rows += [second.push(accel[split:split + 1], times[split:split + 1], speed[split:split + 1]),
             second.push(accel[split + 1:], times[split + 1:], speed[split + 1:]),
             second.finish()]
    # Bit for bit the same as the same calls without the restart.
    np.testing.assert_array_equal(np.vstack(rows), whole)


def test_state_of_another_gain_file_is_refused(tmp_path, drive):
    accel, times, _speed = drive
    recoverer = StreamingRecoverer(GAIN_FILES["linear-phase"])
    recoverer.push(accel[:10], times[:10])
    state = recoverer.state_dict()
    with pytest.raises(ValueError, match="saved with another gain file"):
        StreamingRecoverer.from_state(GAIN_FILES["causal"], state)
    with pytest.raises(ValueError, match="not a road-env-runtime-state file of version 1 or 2"):
        StreamingRecoverer.from_state(GAIN_FILES["linear-phase"], state | {"version": 7})
    with pytest.raises(ValueError, match=r"state: missing field\(s\) 'times'"):
        StreamingRecoverer.from_state(GAIN_FILES["linear-phase"],
                                      {k: v for k, v in state.items() if k != "times"})


def test_memory_stays_constant(drive):
    accel, times, _ = drive
    recoverer = StreamingRecoverer(GAIN_FILES["adaptive"])
    speed = np.full(len(times), 20.0)
    sizes = []
    for lap in range(4):
        recoverer.push(accel, times + lap * len(times) / FS, speed)
        sizes.append(_count_numbers(recoverer.state_dict()))
    assert sizes[1] == sizes[2] == sizes[3]


def _count_numbers(value) -> int:
    if isinstance(value, dict):
        return sum(_count_numbers(v) for v in value.values())
    if isinstance(value, list):
        return sum(_count_numbers(v) for v in value)
    return 1


BAD_SAMPLES = {
    "nan accel": lambda a, t: a.__setitem__((500, 1), np.nan),
    "inf accel": lambda a, t: a.__setitem__((500, 0), np.inf),
    "nan time": lambda a, t: t.__setitem__(500, np.nan),
    "time backwards": lambda a, t: t.__setitem__(500, t[499] - 0.001),
    "time standing": lambda a, t: t.__setitem__(500, t[499]),
    "other rate": lambda a, t: t.__setitem__(slice(500, None), t[500:] + 0.3 / FS),
}


@pytest.mark.parametrize("kind", list(BAD_SAMPLES))
@pytest.mark.parametrize("one_by_one", [False, True])
def test_bad_sample_raises_and_loses_nothing(drive, kind, one_by_one):
    gain_file = GAIN_FILES["causal"]
    accel, times, speed = drive
    clean, _ = run(gain_file, accel, times, speed)
    bad_accel, bad_times = accel.copy(), times.copy()
    BAD_SAMPLES[kind](bad_accel, bad_times)
    recoverer = StreamingRecoverer(gain_file)
    produced = []
    with pytest.raises(BadSampleError) as error:
        if one_by_one:
            for k in range(490, 510):
                if k == 490:
                    produced.append(recoverer.push(bad_accel[:490], bad_times[:490]))
                produced.append(recoverer.push(bad_accel[k:k + 1], bad_times[k:k + 1]))
        else:
            recoverer.push(bad_accel, bad_times)
    assert error.value.index == 500 and f"bad sample 500: {error.value.reason}" == str(
        error.value)
    produced.append(error.value.rows)
    # Nothing produced is lost: the rows so far are the clean run's first 500.
    np.testing.assert_allclose(np.vstack(produced), clean[:500], rtol=0, atol=1e-13)
    # The recoverer stopped just before the bad sample: the corrected rest continues it.
    rest = recoverer.push(accel[500:], times[500:])
    np.testing.assert_allclose(np.vstack([*produced, rest]), clean, rtol=0, atol=1e-13)


@pytest.mark.parametrize("one_by_one", [False, True])
def test_hold_mode_repairs_and_counts(drive, one_by_one):
    gain_file = GAIN_FILES["linear-phase"]
    accel, times, speed = drive
    bad_accel, bad_times = accel.copy(), times.copy()
    bad_accel[300, 0] = np.nan
    bad_accel[301, :] = np.inf  # two bad samples in a row hold the same value
    bad_times[800] = -5.0
    bad_accel[1500, 1] = np.nan
    bad_times[1500] = np.nan  # one sample, two bad fields: counted once
    held = accel.copy()
    held[300, 0] = held[301, 0] = accel[299, 0]
    held[301, 1] = accel[300, 1]
    held[1500, 1] = accel[1499, 1]
    expected, _ = run(gain_file, held, times, speed)
    sizes = [1] * len(times) if one_by_one else [777]
    rows, recoverer = run(gain_file, bad_accel, bad_times, speed, sizes=sizes, on_bad="hold")
    assert recoverer.repaired == 4
    np.testing.assert_allclose(rows, expected, rtol=0, atol=1e-12)


def test_shape_errors_consume_nothing(drive):
    accel, times, _speed = drive
    recoverer = StreamingRecoverer(GAIN_FILES["linear-phase"], on_bad="hold")
    with pytest.raises(ValueError, match=r"accel must have shape \(n, 2\)"):
        recoverer.push(accel[:10, :1], times[:10])
    with pytest.raises(ValueError, match="times must have 10 entries"):
        recoverer.push(accel[:10], times[:9])
    assert recoverer.n_samples == 0
    adaptive = StreamingRecoverer(GAIN_FILES["adaptive"])
    with pytest.raises(ValueError, match="pass the speed"):
        adaptive.push(accel[:10], times[:10])
    recoverer.finish()
    with pytest.raises(ValueError, match="finished"):
        recoverer.push(accel[:10], times[:10])


def test_default_clock_and_options(drive):
    accel, times, speed = drive
    with_times, _ = run(GAIN_FILES["causal"], accel, times, speed)
    recoverer = StreamingRecoverer(GAIN_FILES["causal"])
    rows = np.vstack([recoverer.push(accel[:5]), recoverer.push(accel[5:])])
    np.testing.assert_allclose(rows, with_times, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="on_bad must be one of"):
        StreamingRecoverer(GAIN_FILES["causal"], on_bad="skip")
    with pytest.raises(ValueError, match="rate_tolerance"):
        StreamingRecoverer(GAIN_FILES["causal"], rate_tolerance=0.0)


def test_unstable_policy_choice_is_refused_and_counted(drive, monkeypatch):
    from road_env.policy import MLPPolicy

    accel, times, speed = drive
    monkeypatch.setattr(MLPPolicy, "gains", lambda self, features: np.array([1.0, -5.0, 3.0]))
    rows, recoverer = run(GAIN_FILES["adaptive"], accel, times, speed, sizes=[333] * 8)
    assert recoverer.switches == 0
    assert recoverer.rejected_switches == len(times) // 100
    fixed = GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS,
                            latency_samples=150)
    expected, _ = run(fixed, accel, times, speed)
    np.testing.assert_allclose(rows, expected, rtol=0, atol=1e-12)


def test_stream_shorter_than_the_latency(drive):
    gain_file = GAIN_FILES["adaptive"]  # latency 150 samples
    accel, times, speed = drive
    recoverer = StreamingRecoverer(gain_file)
    assert recoverer.push(accel[:50], times[:50], speed[:50]).shape == (0, 2)
    rows = recoverer.finish()
    recovered = gain_file.observer().recover(accel[:50].T, FS)
    expected = linear_phase_filter(recovered, gain_file.highpass, FS, 150)
    np.testing.assert_array_equal(rows[:, 0], times[:50])
    np.testing.assert_allclose(rows[:, 1], expected, rtol=0, atol=1e-13)
    assert recoverer.finish().shape == (0, 2)  # finishing twice gives nothing more


def test_hold_mode_repairs_speed(drive):
    gain_file = GAIN_FILES["adaptive"]
    accel, times, speed = drive
    bad_speed = speed.copy()
    bad_speed[250] = np.nan
    bad_speed[251] = -3.0
    held = speed.copy()
    held[250] = held[251] = speed[249]
    expected, _ = run(gain_file, accel, times, held)
    rows, recoverer = run(gain_file, accel, times, bad_speed, sizes=[100, 1, 1000],
                          on_bad="hold")
    assert recoverer.repaired == 2
    np.testing.assert_allclose(rows, expected, rtol=0, atol=1e-12)
    with pytest.raises(BadSampleError, match="bad sample 250: speed is nan"):
        run(gain_file, accel, times, bad_speed)


def _hostile_times(times: np.ndarray, edits: list[tuple[int, str]]) -> tuple[np.ndarray, ...]:
    """Times with duplicated samples, gaps, glitches and NaN values at ``edits``."""
    keep = np.ones(times.size, dtype=bool)
    times = times.copy()
    extra = []
    for index, kind in edits:
        if kind == "gap":
            times[index:] += 7 / FS
        elif kind == "glitch":
            times[index] += 0.37 / FS
        elif kind == "drop":
            keep[index] = False
        else:
            extra.append(index)
    order = np.sort(np.concatenate([np.flatnonzero(keep), extra]).astype(int), kind="stable")
    return order, times


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=st.lists(st.tuples(st.integers(1, 2399), st.sampled_from(
           ["gap", "glitch", "drop", "duplicate"])), max_size=6),
       nan_at=st.lists(st.integers(0, 2399), max_size=3),
       sizes=st.lists(st.integers(1, 700), min_size=1, max_size=30))
def test_hold_repairs_do_not_depend_on_chunking(drive, edits, nan_at, sizes):
    """Duplicates, gaps and glitches cut anywhere by chunk boundaries: the same rows and
    counts; every row finite, times strictly increasing."""
    gain_file = GAIN_FILES["linear-phase"]
    accel, times, speed = drive
    order, shifted = _hostile_times(times, edits)
    accel, times, speed = accel[order].copy(), shifted[order], speed[order]
    accel[[i for i in nan_at if i < len(times)], 0] = np.nan
    outcomes = []
    for chunking in ([len(times)], sizes):
        recoverer = StreamingRecoverer(gain_file, on_bad="hold")
        pieces, start = [], 0
        try:
            for size in chunking * (len(times) // sum(chunking) + 1):
                if start >= len(times):
                    break
                stop = min(start + size, len(times))
                pieces.append(recoverer.push(accel[start:stop], times[start:stop]))
                start = stop
            pieces.append(recoverer.finish())
            refused = None
        except BadSampleError as error:
            pieces.append(error.rows)
            refused = error.index
        rows = np.vstack(pieces)
        assert np.all(np.isfinite(rows)) and np.all(np.diff(rows[:, 0]) > 0)
        outcomes.append((rows, refused, dict(recoverer.repairs)))
    (whole, refused, repairs), (chunked, refused_chunked, repairs_chunked) = outcomes
    assert refused == refused_chunked
    if refused is None:
        assert repairs == repairs_chunked
    np.testing.assert_allclose(chunked, whole, rtol=0, atol=1e-12)
