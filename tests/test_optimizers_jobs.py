"""``--jobs``: runs and scores in local processes give the serial comparison, and progress."""

import io
import time

import numpy as np
import pytest
from optimizer_helpers import SMALL

from optimizers import jobs as jobs_module
from optimizers.compare import run_comparison
from road_env.progress import Plan

NAMES = ["random", "schedule"]  # a static optimiser and a policy
OPTIONS = {"schedule": {"n_speeds": 1, "cell_drives": 2, "cell_s": 4.0, "cell_budget": 6}}
ADAPTIVE_TEST = (2, 6.0)


def compare(jobs, plan=None):
    return run_comparison(SMALL.with_(sensors="sprung"), NAMES, 12, [0, 1], plan=plan,
                          options=OPTIONS, adaptive_test=ADAPTIVE_TEST, jobs=jobs)


@pytest.fixture(scope="module")
def serial():
    return compare(1)


def test_processes_give_the_serial_comparison(serial):
    log = io.StringIO()
    with Plan([], stream=log, terminal=False) as plan:
        parallel = compare(2, plan)
    for name in NAMES:
        for a, b in zip(serial.runs[name], parallel.runs[name], strict=True):
            assert a.result.seed == b.result.seed
            np.testing.assert_array_equal(a.result.gains, b.result.gains)
            np.testing.assert_array_equal(a.result.history, b.result.history)
            assert a.test.penalty == b.test.penalty
            assert a.adaptive.penalty == b.adaptive.penalty
            assert a.bounds == b.bounds
    policy = parallel.runs["schedule"][0]
    assert policy.result.is_policy and policy.adaptive.adaptive
    assert policy.adaptive_constant.penalty == serial.runs["schedule"][0].adaptive_constant.penalty
    assert parallel.oracle.score.penalty == serial.oracle.score.penalty
    np.testing.assert_array_equal(parallel.oracle.base, serial.oracle.base)
    assert parallel.reference.penalty == serial.reference.penalty
    # One progress line per finished run and score, whatever order they finished in.
    lines = log.getvalue()
    for name in NAMES:
        for seed in (0, 1):
            assert f"{name} seed {seed}: training penalty" in lines
    assert "changing drives: schedule seed 1, adapting" in lines and "oracle:" in lines


def test_in_flight_work_counts_until_its_record_replaces_it():
    with Plan([("run", 2.0), ("run", 2.0)], quiet=True) as plan:
        plan.in_flight(1.0)  # two runs planned, 1 s spent on them so far
        assert plan.progress.fraction == pytest.approx(1.0 / 4.0)
        plan.in_flight(10.0)  # never more than the rest of the plan
        assert plan.progress.fraction == pytest.approx(1.0)
        plan.in_flight(3.5)
        plan.record("run", "first", 3.0)  # what it took, off the work in flight
        # The factor 3/2 re-estimates the second run (3 s); 0.5 s of it is in flight.
        assert plan.progress.fraction == pytest.approx(3.5 / 6.0)
        plan.in_flight(1.5)
        assert plan.progress.fraction == pytest.approx(4.5 / 6.0)


def test_as_completed_in_flight_yields_every_future_and_reports_the_busy_seconds():
    from concurrent.futures import ThreadPoolExecutor

    class Recorder:
        def __init__(self) -> None:
            self.seconds: list[float] = []

        def in_flight(self, seconds: float) -> None:
            self.seconds.append(seconds)

    plan = Recorder()
    def task(seconds: float) -> tuple[None, float]:  # as the module's tasks return
        time.sleep(seconds)
        return None, seconds

    with ThreadPoolExecutor(2) as pool:
        futures = [pool.submit(task, t) for t in (0.1, 0.6, 0.3)]
        done = list(jobs_module.as_completed_in_flight(futures, plan, 2, poll_s=0.02))
    assert sorted(map(id, done)) == sorted(map(id, futures))
    # Two workers busy: twice the wall seconds, less the seconds of the tasks that ended.
    # The peak is just before the 0.6 s task ends: 2 x 0.6 - 0.1 - 0.3 (+ polling slack).
    assert 0.6 < max(plan.seconds) < 0.95


def test_record_counts_work_done_elsewhere():
    log = io.StringIO()
    with Plan([("run", 2.0), ("run", 2.0)], stream=log, terminal=False) as plan:
        plan.record("run", "first: 0.5", 3.0)
        # The kind's factor (3 s measured for 2 estimated) re-estimates the second.
        assert plan.progress.fraction == pytest.approx(3.0 / 6.0)
        plan.record("run", "second: 0.4", 1.0)
        assert plan.progress.fraction == 1.0
    assert log.getvalue().splitlines()[0].endswith("first: 0.5")


def test_policy_setup_seconds_plan_the_cells_teacher_and_validation():
    from optimizers.costs import UnitCosts, policy_setup_seconds
    from optimizers.registry import registry

    costs = UnitCosts(evaluation=0.01, test_score=0.1, window=0.001, kalman_sample=1e-6,
                      test_samples=1000)
    settings = SMALL.with_(sensors="sprung")
    n_cells = len(settings.randomisation.road_classes) * 3
    schedule = policy_setup_seconds(registry.create("schedule"), costs, settings)
    # Each cell: 40 evaluations on 8 x 10 s drives, against the problem's drives' cost.
    data = 8 * 10.0 / (settings.n_roads * settings.duration)
    assert schedule == pytest.approx(n_cells * 40 * 0.01 * data)
    rl = policy_setup_seconds(registry.create("rl"), costs, settings)
    windows = round(settings.duration)
    assert rl == pytest.approx(schedule + (1024 + 3 * 8 * windows) * 0.001)
    assert policy_setup_seconds(registry.create("ga"), costs, settings) == 0.0
    assert policy_setup_seconds(registry.create("rl", teacher=None), costs, settings) == 0.0
