"""road_env.progress: weighted fractions, a line per stage, heartbeats, quiet, the bar."""

import io
import itertools
import re
import time

import pytest

from road_env.progress import Progress

LINE = re.compile(r"^job: \[ *([\d.]+) s\] +(\d+)% (ETA [\d.]+ s)? *(.*)$")


class Terminal(io.StringIO):
    def isatty(self):
        return True


def parse(log):
    lines = log.getvalue().splitlines()
    parsed = [LINE.match(line) for line in lines]
    assert all(parsed), lines
    return [(float(m[1]), int(m[2]), m[3], m[4]) for m in parsed]


def test_fraction_is_weighted_by_cost_and_lines_name_each_stage():
    log = io.StringIO()
    with Progress(10.0, label="job", stream=log, terminal=False, heartbeat_s=60) as progress:
        with progress.stage("cheap", cost=1.0):
            pass
        with progress.stage("dear", cost=7.0) as stage:
            progress.advance(3.0)
            assert progress.fraction == pytest.approx(0.4)
            stage.advance(100.0)  # clipped to the stage's cost
            assert progress.fraction == pytest.approx(0.8)
            stage.done("dear: best 0.25")
        with progress.stage("last", cost=2.0):
            pass
    lines = parse(log)
    assert [(pct, text) for _, pct, _, text in lines] == [
        (10, "cheap"), (80, "dear: best 0.25"), (100, "last"), (100, lines[-1][3])]
    assert lines[-1][3].startswith("done in")
    assert lines[0][2] is not None and lines[2][2] is None  # an ETA until the end
    assert progress.fraction == 1.0


def test_costs_beyond_the_total_never_pass_100_percent():
    log = io.StringIO()
    with Progress(2.0, stream=log, terminal=False, heartbeat_s=60) as progress:
        for _ in range(3):
            with progress.stage("over", cost=1.5):
                pass
    assert progress.fraction == 1.0 and progress.done_cost == 2.0


def test_heartbeat_names_the_running_stage_when_a_stage_is_long():
    log = io.StringIO()
    with Progress(1.0, label="job", stream=log, terminal=False, heartbeat_s=0.1) as progress:
        with progress.stage("training", cost=1.0) as stage:
            time.sleep(0.25)
            stage.status("training 50/100 steps")
            time.sleep(0.25)
    lines = parse(log)
    beats = [text for _, _, _, text in lines if text.startswith("...")]
    assert "... training" in beats and "... training 50/100 steps" in beats
    times = [0.0] + [t for t, *_ in lines]
    # Lines carry 0.1 s resolution; the load of a shared machine gets some slack.
    assert max(b - a for a, b in itertools.pairwise(times)) < 0.35


def test_quiet_prints_nothing_even_on_a_terminal():
    log = Terminal()
    with Progress(1.0, stream=log, quiet=True, heartbeat_s=0.05) as progress:
        with progress.stage("x", cost=1.0):
            time.sleep(0.12)
    assert log.getvalue() == "" and progress.fraction == 1.0


def test_a_terminal_gets_one_bar():
    pytest.importorskip("tqdm")
    log = Terminal()
    with Progress(4.0, label="job", stream=log) as progress:
        with progress.stage("half", cost=2.0):
            pass
    assert progress.terminal and "%|" in log.getvalue() and "half" in log.getvalue()
    assert "\n" not in log.getvalue().rstrip("\n")  # redrawn in place, not lines


@pytest.mark.parametrize(("kwargs", "message"), [({"total": 0}, "total must be positive"),
                                                 ({"total": 1, "heartbeat_s": 0},
                                                  "heartbeat_s must be positive")])
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Progress(**kwargs, quiet=True)


def test_plan_corrects_the_estimates_of_a_kind_by_its_measured_stages():
    from road_env.progress import Plan

    log = io.StringIO()
    with Plan([("slow", 0.01), ("slow", 0.01), ("slow", 0.01), ("other", 1.0)],
              stream=log, terminal=False, heartbeat_s=60) as plan:
        assert plan.progress.total == pytest.approx(1.03)
        with plan.stage("slow", "first"):
            time.sleep(0.1)  # ten times its estimate
        progress = plan.progress
        measured = progress.done_cost
        assert measured >= 0.1
        # The two slow stages left are re-estimated at the measured rate; 'other' is not.
        assert progress.total == pytest.approx(measured + 2 * measured + 1.0, rel=1e-6)
        plan.drop("slow")  # one will not run
        assert progress.total == pytest.approx(measured + measured + 1.0, rel=1e-6)
        with plan.stage("other", "half way") as stage:
            time.sleep(0.05)
            stage.advance_to(0.5)  # past 10 %: its own rate, 0.1 s for the stage
            assert progress.total == pytest.approx(measured * 2 + 0.1, abs=0.03)
    assert "half way" in log.getvalue()
    # One slow stage never ran: it is what is left.
    assert progress.total - progress.done_cost == pytest.approx(measured, rel=1e-6)
