"""Tyre lift-off in the streaming runtime: airborne spans found, marked and bridged."""

import itertools
import json

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

import road_env
from road_env.gainfile import GainFile, write_gain_file
from road_env.linear_phase import linear_phase_filter
from road_env.plants import NonlinearQuarterCar
from road_env.plants.base import GRAVITY
from road_env.runtime import StreamingRecoverer
from road_env.runtime.airborne import bridge_fill
from road_env.runtime.cli import main
from road_env.tyre_force import TyreForceRecovery
from road_env.vehicle import QuarterCar

FS = 200.0
CAR = QuarterCar(ms=400.0, mu=60.0, ks=22000.0, cs=1200.0, kt=260000.0)
RECOVERY = TyreForceRecovery((CAR.ms / CAR.kt, CAR.mu / CAR.kt), leak=0.05)
GAINS = GainFile.create_tyre_force(CAR, FS, RECOVERY)
M = GAINS.filter.latency_samples


@pytest.fixture(scope="module")
def flying():
    """12 s of a car whose wheel leaves an ISO E road at 8 m/s (the truth known)."""
    plant = NonlinearQuarterCar(car=CAR, sensors="both")
    spec = road_env.Randomisation(road_classes=("E",), speed_range=(8.0, 8.0),
                                  parameter_spread=0.0, noise_std=0.02)
    rs = road_env.draw_road_set(np.random.default_rng(3), 1, duration=12.0, fs=FS,
                                sensors="both", randomisation=spec, plant=plant)
    truth = plant.simulate(rs.road[0], FS).airborne
    return rs.measured[0].T.copy(), rs.time, rs.road[0], truth


def run(gain_file, accel, times, sizes=(), **options):
    recoverer = StreamingRecoverer(gain_file, **options)
    pieces, start = [], 0
    for size in [*sizes, len(times)]:
        stop = min(start + size, len(times))
        pieces.append(recoverer.push(accel[start:stop], times[start:stop]))
        start = stop
    return np.vstack([*pieces, recoverer.finish()]), recoverer


def runs_of(mask):
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def band_error(rows, road, keep):
    """Relative RMS error in 1-20 Hz over the samples ``keep`` (2 s left out at each end)."""
    sos = scipy.signal.butter(4, [1.0, 20.0], "bandpass", fs=FS, output="sos")
    truth = scipy.signal.sosfiltfilt(sos, road_env.HighPass().zero_phase(road, FS))
    error = scipy.signal.sosfiltfilt(sos, rows[:, 1]) - truth
    keep = keep.copy()
    keep[:400] = keep[-400:] = False
    return float(np.sqrt(np.sum(error[keep] ** 2) / np.sum(truth[keep] ** 2)))



def write_log(path, times: np.ndarray, accel: np.ndarray) -> None:
    """A both-sensor log in the runtime's CSV format."""
    path.write_text("time,sprung_accel,unsprung_accel\n" + "".join(
        f"{t!r},{s!r},{u!r}\n" for t, (s, u) in zip(times.tolist(), accel.tolist(),
                                                    strict=True)))

def test_bridge_fill_known_answers():
    u = np.array([0.25, 0.5, 0.75])
    # Below the tyre (5 m): the mean of the chord 4 -> 1 and the fall to the landing level.
    np.testing.assert_allclose(bridge_fill(np.full(3, 5.0), u, 4.0, 1.0),
                               [(3.25 + 1) / 2, (2.5 + 1) / 2, (1.75 + 1) / 2])
    # The road cannot be above the flying tyre: a lower raw estimate caps both guesses.
    np.testing.assert_allclose(bridge_fill(np.array([0.0, 2.0, 0.5]), u, 4.0, 1.0),
                               [0.0, (2.0 + 1.0) / 2, 0.5])
    np.testing.assert_allclose(bridge_fill(np.full(3, 5.0), u, None, 2.0), [2.0] * 3)
    np.testing.assert_allclose(bridge_fill(np.array([5.0, 3.0, 1.0]), u, 4.0, None),
                               [4.0, 3.0, 1.0])


def test_the_column_marks_the_true_airborne_samples(flying):
    accel, times, _, truth = flying
    rows, recoverer = run(GAINS, accel, times, airborne_column=True)
    marked = rows[:, 2] == 1.0
    assert set(np.unique(rows[:, 2])) == {0.0, 1.0}
    assert 0.03 < truth.mean() < 0.2  # the drive does fly
    assert marked[truth].all()  # every airborne sample found
    # and next to nothing marked more than one sample (5 ms) away from a true one (where
    # the tyre barely touches: under 2 % of the static load)
    near = np.convolve(truth, np.ones(3), mode="same") > 0
    assert np.count_nonzero(marked & ~near) <= 0.02 * np.count_nonzero(truth)
    assert recoverer.airborne_samples == marked.sum()
    assert recoverer.airborne_share == pytest.approx(marked.mean())
    assert abs(recoverer.airborne_share - truth.mean()) < 0.1 * truth.mean()


def test_bridging_lowers_the_error_outside_the_spans(flying):
    accel, times, road, _ = flying
    bridged, _ = run(GAINS, accel, times, airborne_column=True)
    plain, _ = run(GAINS, accel, times, bridge=False, airborne_column=True)
    np.testing.assert_array_equal(bridged[:, 2], plain[:, 2])
    outside = bridged[:, 2] == 0.0
    # (the 1-20 Hz band-pass of the scoring spreads each span's error over its
    # neighbours: outside 0.073 -> 0.062, everywhere 0.126 -> 0.096)
    before, after = band_error(plain, road, outside), band_error(bridged, road, outside)
    assert after < 0.9 * before
    everywhere = np.ones_like(outside)
    assert band_error(bridged, road, everywhere) < 0.8 * band_error(plain, road, everywhere)


def test_stream_is_the_offline_bridged_road_after_the_filter(flying):
    """Every row is the linear-phase filter of the road bridged over each span that had
    closed when the row was written (the spans open then, straddling it, are not)."""
    accel, times, _, _ = flying
    rows, _ = run(GAINS, accel, times, [1, 1, 500, 1, 333] * 3)
    raw = RECOVERY.recover(accel.T, FS)
    flags = StreamingRecoverer(GAINS)._bridge.flags(accel)
    bridged = raw.copy()
    straddled = np.zeros(raw.size, dtype=bool)
    for start, end in runs_of(flags):
        left = raw[start - 1] if start else None
        u = (np.arange(start, end + 1) - start + 1) / (end - start + 2)
        bridged[start:end + 1] = bridge_fill(raw[start:end + 1], u, left, raw[end + 1])
        # rows m written at sample m + M inside start..end + 1 saw the span open
        straddled[max(0, start - M):max(0, end + 2 - M)] = True
    expected = linear_phase_filter(bridged, GAINS.highpass, FS, M)
    assert flags.any() and (~straddled).sum() > 0.8 * raw.size
    np.testing.assert_allclose(rows[~straddled, 1], expected[~straddled], rtol=0, atol=1e-12)
    # the rows that saw a span open differ from it only by the filter's far taps
    assert np.max(np.abs(rows[:, 1] - expected)) < 1e-3 * np.max(np.abs(expected))


def test_output_does_not_depend_on_chunking(flying):
    accel, times, _, _ = flying
    whole, _ = run(GAINS, accel, times, airborne_column=True)
    flags = StreamingRecoverer(GAINS)._bridge.flags(accel)
    closes = [int(end) + 2 for _, end in runs_of(flags)]
    # cut at every span's closing sample, one sample either side, and one at a time
    cuts = sorted({c + d for c in closes[:12] for d in (-1, 0, 1)})
    at_closes = np.diff([0, *cuts]).tolist()
    first = int(runs_of(flags)[0][0])
    for sizes in ([997, 1000], [7, 1, 1200, 3], at_closes, [first - 5] + [1] * 400):
        chunked, _ = run(GAINS, accel, times, sizes, airborne_column=True)
        assert chunked.shape == whole.shape == (len(times), 3)
        np.testing.assert_array_equal(chunked[:, [0, 2]], whole[:, [0, 2]])
        np.testing.assert_allclose(chunked[:, 1], whole[:, 1], rtol=0, atol=1e-13)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.integers(1, 700), min_size=1, max_size=12))
def test_any_chunking_gives_the_same_rows(flying, sizes):
    accel, times, _, _ = flying
    whole = FLYING_WHOLE.setdefault("rows", run(GAINS, accel, times, airborne_column=True)[0])
    chunked, _ = run(GAINS, accel, times, sizes, airborne_column=True)
    np.testing.assert_array_equal(chunked[:, [0, 2]], whole[:, [0, 2]])
    np.testing.assert_allclose(chunked[:, 1], whole[:, 1], rtol=0, atol=1e-13)


FLYING_WHOLE: dict = {}


@pytest.mark.parametrize("one_by_one", [False, True])
@pytest.mark.parametrize("where", ["in the air", "landed, not yet closed"])
def test_save_and_resume_with_a_span_open_across_the_split(tmp_path, flying, one_by_one,
                                                           where):
    accel, times, _, _ = flying
    flags = StreamingRecoverer(GAINS)._bridge.flags(accel)
    start, end = max(runs_of(flags), key=lambda run: run[1] - run[0])
    # the span is open at the split: in the air, or landed with its closing sample next
    split = int(start) + 1 if where == "in the air" else int(end) + 2
    assert end > start and not flags[end + 1:end + 3].any()
    sizes = [split] + ([1] * 30 if one_by_one else [])
    whole, _ = run(GAINS, accel, times, sizes, airborne_column=True)
    first = StreamingRecoverer(GAINS, airborne_column=True)
    rows = [first.push(accel[:split], times[:split])]
    path = tmp_path / "state.json"
    first.save_state(path)
    saved = json.loads(path.read_text())
    assert saved["version"] == 3 and saved["airborne"]["open_start"] == start
    second = StreamingRecoverer.from_state(GAINS, path)
    assert second.airborne_column
    rest = [1] * 30 if one_by_one else []
    position = split
    for size in [*rest, len(times)]:
        stop = min(position + size, len(times))
        rows.append(second.push(accel[position:stop], times[position:stop]))
        position = stop
    rows.append(second.finish())
    np.testing.assert_array_equal(np.vstack(rows), whole)
    assert second.airborne_samples == int(flags.sum())


def test_bad_airborne_states_are_refused_naming_the_field(flying):
    accel, times, _, _ = flying
    flags = StreamingRecoverer(GAINS)._bridge.flags(accel)
    split = int(runs_of(flags)[0][0]) + 1
    recoverer = StreamingRecoverer(GAINS)
    recoverer.push(accel[:split], times[:split])
    state = recoverer.state_dict()
    for change, message in [({"open_start": split + 5}, "airborne.open_start"),
                            ({"last_air": split + 5}, "airborne.last_air"),
                            ({"spans_held": [[3, 2]]}, r"airborne.spans_held\[0\]"),
                            ({"bridge": 1}, "airborne.bridge"),
                            ({"extra": 0}, "unknown field")]:
        bad = {**state, "airborne": {**state["airborne"], **change}}
        with pytest.raises(ValueError, match=message):
            StreamingRecoverer.from_state(GAINS, bad)
    with pytest.raises(ValueError, match="airborne: must be an object"):
        StreamingRecoverer.from_state(GAINS, {**state, "airborne": None})
    # A version-2 state (before the bridge) of the same stream still loads.
    old = {k: v for k, v in state.items() if k != "airborne"} | {"version": 2}
    assert StreamingRecoverer.from_state(GAINS, old).airborne_samples == 0


def test_a_span_longer_than_the_lookahead_is_marked_and_counted():
    """Free fall (contact force zero) for 1.5 s, with a latency of 0.5 s."""
    gains = GainFile.create_tyre_force(CAR, FS, RECOVERY, latency_samples=100)
    accel = np.random.default_rng(0).normal(0.0, 0.3, (1000, 2))
    accel[400:700] = -GRAVITY
    times = np.arange(1000) / FS
    rows, recoverer = run(gains, accel, times, airborne_column=True)
    np.testing.assert_array_equal(np.flatnonzero(rows[:, 2]), np.arange(400, 700))
    # rows of samples up to 701 - 1 - 100 were written before the landing: not bridged
    assert recoverer._bridge.unbridged_samples == 600 - 400 + 1
    assert "longer than the 100-sample lookahead" in recoverer.airborne_summary()
    chunked, _ = run(gains, accel, times, [1] * 450 + [100, 1, 1], airborne_column=True)
    np.testing.assert_allclose(chunked, rows, rtol=0, atol=1e-13)
    # ended in the air: the span is closed at the end, held at the take-off level at most
    ended, recoverer = run(gains, accel[:600], times[:600], airborne_column=True)
    assert ended[-1, 2] == 1.0 and recoverer._bridge.spans == 1


def test_nothing_airborne_changes_nothing():
    rs = road_env.draw_road_set(np.random.default_rng(21), 1, duration=8.0, fs=FS)
    accel, times = rs.measured[0].T.copy(), rs.time
    rows, recoverer = run(GAINS, accel, times, [1, 700, 3])
    plain, _ = run(GAINS, accel, times, [1, 700, 3], bridge=False)
    assert rows.shape == (len(times), 2) and recoverer.airborne_samples == 0
    np.testing.assert_array_equal(rows, plain)
    expected = linear_phase_filter(RECOVERY.recover(accel.T, FS), GAINS.highpass, FS, M)
    np.testing.assert_allclose(rows[:, 1], expected, rtol=0, atol=1e-13)
    assert recoverer.airborne_summary() == ("airborne 0.00 % of the samples (0 in 0 spans, "
                                            "bridged)")


@pytest.mark.parametrize("gain_file", [
    GainFile.create(road_env.THESIS_CAR, "sprung", 300.0, [3.0], FS),
    GainFile.create_tyre_force(CAR, FS, RECOVERY, mode="causal"),
], ids=["body sensor only", "causal"])
def test_no_lift_off_test_without_both_sensors_or_the_lookahead(gain_file):
    recoverer = StreamingRecoverer(gain_file)
    assert not recoverer.detects_airborne
    assert recoverer.airborne_share is None and recoverer.airborne_summary() is None
    assert recoverer.state_dict()["airborne"] is None
    with pytest.raises(ValueError, match="airborne_column needs the lift-off test"):
        StreamingRecoverer(gain_file, airborne_column=True)


def test_observer_files_of_both_sensors_run_the_test_on_the_files_car():
    gain_file = GainFile.create(CAR, "both", 1.0, [3.0, 30.0], FS)
    recoverer = StreamingRecoverer(gain_file)
    assert recoverer.detects_airborne and recoverer._bridge.b == CAR.mu / CAR.ms


def test_cli_writes_the_column_and_the_share(tmp_path, capsys, flying):
    accel, times, _, _ = flying
    gains, source = tmp_path / "g.json", tmp_path / "in.csv"
    write_gain_file(gains, GAINS)
    write_log(source, times, accel)
    expected, recoverer = run(GAINS, accel, times, airborne_column=True)
    marked = tmp_path / "marked.csv"
    assert main(["--gains", str(gains), "--input", str(source), "--output", str(marked),
                 "--airborne-column"]) == 0
    lines = marked.read_text().splitlines()
    assert lines[0] == "time,road,airborne"
    assert {line.rsplit(",", 1)[1] for line in lines[1:]} == {"0", "1"}
    out = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_array_equal(out, expected)
    share = 100 * recoverer.airborne_share
    assert f"airborne {share:.2f} % of the samples" in capsys.readouterr().err
    # without the option: the same road, two columns, the share still in the summary
    plain = tmp_path / "plain.csv"
    assert main(["--gains", str(gains), "--input", str(source), "--output", str(plain)]) == 0
    assert plain.read_text().splitlines()[0] == "time,road"
    assert f"airborne {share:.2f} %" in capsys.readouterr().err
    body = tmp_path / "body.json"
    write_gain_file(body, GainFile.create(road_env.THESIS_CAR, "sprung", 300.0, [3.0], FS))
    assert main(["--gains", str(body), "--input", str(source), "--output", str(plain),
                 "--airborne-column"]) == 2
    assert "--airborne-column" in capsys.readouterr().err


def test_condition_flags_segments_from_the_runtimes_column(tmp_path, capsys, flying):
    import csv

    from road_env.runtime.condition import main as condition

    accel, times, _, truth = flying
    gains, log = tmp_path / "g.json", tmp_path / "log.csv"
    write_gain_file(gains, GAINS)
    write_log(log, times, accel)
    assert condition(["--gains", str(gains), "--input", str(log), "--out",
                      str(tmp_path / "out"), "--speed", "8", "--segment", "10",
                      "--no-figure"]) == 0
    err = capsys.readouterr().err
    share = float(err.split("with the wheel airborne (")[1].split(" %")[0])
    assert abs(share - 100 * truth.mean()) < 0.1 * 100 * truth.mean()
    with (tmp_path / "out" / "segments.csv").open() as stream:
        flags = [row["airborne"] == "true" for row in csv.DictReader(stream)]
    segment = (np.arange(truth.size) / FS * 8.0 // 10.0).astype(int)
    assert flags == [bool(truth[segment == k].any()) for k in range(len(flags))]


def test_a_margin_widens_the_spans_as_calibrations_spread_mask_on_both_paths(flying):
    from road_env.calibration.liftoff import spread_mask
    from road_env.linear_phase import linear_phase_taps
    from road_env.runtime.airborne import AirborneBridge
    from road_env.runtime.stream_filters import StreamingFIR

    accel, _, _, _ = flying
    raw = RECOVERY.recover(accel.T, FS)
    taps = linear_phase_taps(GAINS.highpass, FS, M)
    blocks, by_block = AirborneBridge(CAR.mu / CAR.ms, FS, M, margin_s=0.02), StreamingFIR(taps)
    steps, by_step = AirborneBridge(CAR.mu / CAR.ms, FS, M, margin_s=0.02), StreamingFIR(taps)
    cuts = [0, 999, 1000, 1700, raw.size]
    y_block = np.concatenate([blocks.block(raw[a:b], accel[a:b], by_block)
                              for a, b in itertools.pairwise(cuts)])
    y_step = np.array([steps.step(float(x), v, by_step)
                       for x, v in zip(raw, accel.tolist(), strict=True)])
    np.testing.assert_allclose(y_step, y_block, rtol=0, atol=1e-13)
    expected = spread_mask(blocks.flags(accel), FS, 0.02)
    np.testing.assert_array_equal(blocks.column(0, raw.size), expected)
    np.testing.assert_array_equal(steps.column(0, raw.size), expected)
    assert blocks.span_samples == steps.span_samples > expected.sum() - 4 * blocks.margin
    with pytest.raises(ValueError, match="half the latency"):
        AirborneBridge(0.15, FS, 10, margin_s=0.05)


def test_batch_summary_gives_the_share_of_airborne_samples(tmp_path, flying):
    import csv

    from road_env.runtime.batch import main as batch

    accel, times, _, _ = flying
    gains, log = tmp_path / "g.json", tmp_path / "log.csv"
    write_gain_file(gains, GAINS)
    write_log(log, times, accel)
    expected, _ = run(GAINS, accel, times, airborne_column=True)  # (the log as is)
    assert batch(["--gains", str(gains), "--inputs", str(log), "--out", str(tmp_path / "out"),
                  "--speed", "8", "--segment", "10", "--quiet"]) == 0
    with (tmp_path / "out" / "summary.csv").open() as stream:
        (row,) = list(csv.DictReader(stream))
    assert abs(float(row["airborne_percent"]) - 100 * expected[:, 2].mean()) < 1.0
    assert int(row["airborne_segments"]) > 0
