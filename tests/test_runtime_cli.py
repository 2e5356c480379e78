"""``python -m road_env.runtime``: files, pipes, bad lines, resume."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import road_env
from road_env.gainfile import GainFile, write_gain_file
from road_env.runtime import StreamingRecoverer
from road_env.runtime.cli import main

ROOT = Path(__file__).resolve().parents[1]
FS = 200.0


@pytest.fixture(scope="module")
def stream():
    road_set = road_env.draw_road_set(np.random.default_rng(5), 1, duration=6.0, fs=FS)
    accel = road_set.measured[0].T.copy()
    times = np.arange(accel.shape[0]) / FS
    return accel, times


@pytest.fixture(scope="module")
def gains_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("gains") / "gains.json"
    write_gain_file(path, GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS,
                                          latency_samples=120))
    return path


def csv_text(accel, times, lines=None):
    """Header in another order than the API's, plus a column the runtime ignores."""
    rows = [f"{t!r},note,{u!r},{s!r}\n" for t, (s, u) in zip(times.tolist(), accel.tolist(),
                                                             strict=True)]
    if lines:
        for index, text in lines.items():
            rows[index] = text
    return "time,comment,unsprung_accel,sprung_accel\n" + "".join(rows)


def expected_rows(gains_path, accel, times):
    recoverer = StreamingRecoverer(road_env.gainfile.read_gain_file(gains_path))
    return np.vstack([recoverer.push(accel, times), recoverer.finish()])


def read_output(text):
    lines = text.splitlines()
    assert lines[0] == "time,road"
    return np.array([[float(v) for v in line.split(",")] for line in lines[1:]]).reshape(-1, 2)


def test_cli_on_files(tmp_path, stream, gains_path):
    accel, times = stream
    source, sink = tmp_path / "in.csv", tmp_path / "out.csv"
    source.write_text(csv_text(accel, times))
    done = subprocess.run([sys.executable, "-m", "road_env.runtime", "--gains", str(gains_path),
                           "--input", str(source), "--output", str(sink)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{len(times)} samples in, {len(times)} rows out, 0 repaired" in done.stderr
    # repr round-trips: the file holds exactly what the Python API returns.
    np.testing.assert_array_equal(read_output(sink.read_text()),
                                  expected_rows(gains_path, accel, times))


def test_cli_on_a_pipe_in_small_blocks(stream, gains_path):
    accel, times = stream
    done = subprocess.run([sys.executable, "-m", "road_env.runtime", "--gains", str(gains_path),
                           "--block-rows", "97", "--quiet"],
                          input=csv_text(accel, times), capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    np.testing.assert_allclose(read_output(done.stdout), expected_rows(gains_path, accel, times),
                               rtol=0, atol=1e-12)


def run_main(tmp_path, text, *options):
    source, sink = tmp_path / "in.csv", tmp_path / "out.csv"
    source.write_text(text)
    status = main(["--input", str(source), "--output", str(sink), *options])
    return status, sink.read_text() if sink.exists() else ""


@pytest.mark.parametrize(("bad_line", "problem"), [
    ("0.5,note,1.0\n", "3 fields, the header has 4"),
    ("0.5,note,x,1.0\n", "unsprung_accel is not a number: 'x'"),
    ("0.5,note,,1.0\n", "unsprung_accel is empty"),
    ("0.5,note,nan,1.0\n", "unsprung_accel is nan"),
    ("2.0,note,1.0,1e308\n", "sprung_accel is 1e+308 m/s^2, beyond the physical bound"),
    ("0.4,note,1.0,1.0\n", "time 0.4 s does not advance from 1.995 s"),
])
def test_bad_line_stops_and_keeps_what_was_produced(tmp_path, capsys, stream, gains_path,
                                                    bad_line, problem):
    accel, times = stream
    status, out = run_main(tmp_path, csv_text(accel, times, {400: bad_line}),
                           "--gains", str(gains_path), "--block-rows", "150")
    assert status == 3
    err = capsys.readouterr().err
    assert f"in.csv: line 402: {problem}" in err  # header is line 1
    assert "the last 120 completed by holding the last value" in err
    produced = read_output(out)
    # Every row of the 400 good samples, the 120 the filter held completed as at an end.
    np.testing.assert_allclose(produced, expected_rows(gains_path, accel[:400], times[:400]),
                               rtol=0, atol=1e-12)
    clean = expected_rows(gains_path, accel, times)
    np.testing.assert_allclose(produced[:280], clean[:280], rtol=0, atol=1e-12)


def test_hold_mode_repairs_lines(tmp_path, capsys, stream, gains_path):
    accel, times = stream
    text = csv_text(accel, times, {400: "0.5,note,1.0\n", 700: "x,note,,1e999\n"}) + "\n"
    status, out = run_main(tmp_path, text, "--gains", str(gains_path), "--on-bad", "hold")
    assert status == 0
    assert "2 repaired" in capsys.readouterr().err
    produced = read_output(out)
    assert produced.shape == (len(times), 2)  # the blank last line is no sample
    held = accel.copy()
    held[400] = accel[399]
    held[700] = accel[699]
    np.testing.assert_allclose(produced, expected_rows(gains_path, held, times), rtol=0,
                               atol=1e-12)


def test_save_state_and_resume_equal_one_run(tmp_path, capsys, stream, gains_path):
    accel, times = stream
    state = tmp_path / "state.json"
    whole = csv_text(accel, times).splitlines(keepends=True)
    header, body = whole[0], whole[1:]
    status, first = run_main(tmp_path, header + "".join(body[:500]), "--gains", str(gains_path),
                             "--save-state", str(state))
    assert status == 0 and state.exists()
    status, second = run_main(tmp_path, header + "".join(body[500:]), "--gains",
                              str(gains_path), "--resume", str(state))
    assert status == 0
    joined = read_output(first + second)
    np.testing.assert_allclose(joined, expected_rows(gains_path, accel, times), rtol=0,
                               atol=1e-12)


def test_missing_column_and_bad_gain_file(tmp_path, capsys, gains_path):
    status, _ = run_main(tmp_path, "time,sprung_accel\n0,1\n", "--gains", str(gains_path))
    assert status == 2
    assert "lacks column(s) unsprung_accel" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    status, _ = run_main(tmp_path, "time\n", "--gains", str(bad))
    assert status == 2
    assert f"{bad}: gain file: missing field(s)" in capsys.readouterr().err


def test_help_documents_the_columns(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for word in ("--gains", "--input", "--output", "--on-bad", "sprung_accel", "unsprung_accel",
                 "speed", "time,road", "latency", "exit status"):
        assert word in text


def test_adaptive_gain_file_reads_the_speed_column(tmp_path, capsys, stream):
    from tests.test_gainfile import small_policy

    accel, times = stream
    gains = tmp_path / "adaptive.json"
    gain_file = GainFile.create(road_env.THESIS_CAR, "both", 1.0, [3.0, 30.0], FS,
                                mode="causal", policy=small_policy())
    write_gain_file(gains, gain_file)
    speed = np.linspace(10.0, 25.0, len(times))
    text = "speed," + csv_text(accel, times).replace("\n", "\n#", 1)
    lines = text.split("\n#")[1].splitlines(keepends=True)
    body = "".join(f"{v!r},{row}" for v, row in zip(speed.tolist(), lines, strict=True))
    status, out = run_main(tmp_path, text.split("\n#")[0] + "\n" + body, "--gains", str(gains))
    assert status == 0
    assert f"{len(times) // 100 - 1} gain switches" in capsys.readouterr().err
    recoverer = StreamingRecoverer(gain_file)
    expected = np.vstack([recoverer.push(accel, times, speed), recoverer.finish()])
    np.testing.assert_array_equal(read_output(out), expected)
    status, _ = run_main(tmp_path, csv_text(accel, times), "--gains", str(gains))
    assert status == 2
    assert "lacks column(s) speed" in capsys.readouterr().err
