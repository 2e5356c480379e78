"""A comparison's independent pieces of work, as tasks for local processes (``--jobs``).

Every optimiser run (one optimiser, one seed) depends only on the problem's settings, its
budget, seed and options; so does every score on the held-out changing drives, drive by
drive. Each task here is a module-level function of those picklable values that builds
what it needs in the process it runs in, once per process (the training penalty, the
test scorer, the changing drives' environment), and returns its result with the seconds
it took, for the progress. Results are those of the serial run, whatever the number of
processes and the order in which they finish (``tests/test_optimizers_jobs.py``).
"""

from __future__ import annotations

import contextlib
import functools
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from functools import lru_cache
from typing import Any

import numpy as np

from optimizers.adaptive import AdaptiveScore, AdaptiveTest
from optimizers.base import Problem, Result
from optimizers.problem import ProblemSettings, TestScore, TestScorer, build_problem, warm_up
from optimizers.registry import registry
from road_env.envs import DriveResult

__all__ = ["MAX_DEFAULT_JOBS", "as_completed_in_flight", "default_jobs", "open_pool",
           "run_optimizer", "score_constant", "score_kalman", "score_oracle_drive",
           "score_policy", "score_structures"]

#: At most this many processes by default: each imports torch (~0.3 GB), and a comparison
#: has a few dozen tasks.
MAX_DEFAULT_JOBS = 8


def default_jobs() -> int:
    """The CPUs this process may run on (at most :data:`MAX_DEFAULT_JOBS`)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, MAX_DEFAULT_JOBS))


def as_completed_in_flight(futures: Iterable[Future], plan: Any, jobs: int,
                           poll_s: float = 1.0) -> Iterator[Future]:
    """The futures of this module's tasks as they complete (``as_completed``), telling
    ``plan`` (a :class:`road_env.progress.Plan`) every ``poll_s`` about the work in flight.

    The processes have spent ``jobs`` times the wall seconds since the call, less the
    seconds of the tasks that ended (every task returns ``(value, seconds)``), on the tasks
    still running: :meth:`Plan.in_flight` counts that as done until their records come, so
    the ETA holds while nothing has finished (from the setup's rate it grew tenfold).
    """
    pending = set(futures)
    started = time.perf_counter()
    ended = 0.0
    while pending:
        finished, pending = wait(pending, timeout=poll_s, return_when=FIRST_COMPLETED)
        for future in finished:
            if future.exception() is None:
                ended += float(future.result()[1])
            yield future  # the caller records it (or raises its error)
        if pending:
            plan.in_flight(jobs * (time.perf_counter() - started) - ended)
    plan.in_flight(0.0)  # all recorded: what was guessed in flight was idle time


@contextlib.contextmanager
def open_pool(jobs: int, settings: ProblemSettings) -> Iterator[ProcessPoolExecutor]:
    """``jobs`` spawned processes, each with one BLAS thread and the training penalty built.

    spawn, not fork: the parent runs threads (the progress heartbeat, BLAS pools). On an
    error or Ctrl-C the tasks not started are cancelled and the parent does not wait for
    the running ones (a training can take a minute).
    """
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(jobs, mp_context=context, initializer=warm_up,
                               initargs=(settings,))
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


@lru_cache(maxsize=4)
def _problem(settings: ProblemSettings) -> Problem:
    return build_problem(settings)


@lru_cache(maxsize=4)
def _scorer(settings: ProblemSettings) -> TestScorer:
    return TestScorer(settings)


@lru_cache(maxsize=4)
def _adaptive(settings: ProblemSettings, drives: int, duration: float) -> AdaptiveTest:
    return AdaptiveTest(settings, drives, duration)


def _timed(task: Callable[..., Any]) -> Callable[..., tuple[Any, float]]:
    """A task that also returns the seconds it took in its process (for the progress)."""
    @functools.wraps(task)
    def timed(*args: Any) -> tuple[Any, float]:
        started = time.perf_counter()
        value = task(*args)
        return value, time.perf_counter() - started

    return timed


@_timed
def run_optimizer(settings: ProblemSettings, name: str, seed: int, budget: int,
                  options: dict) -> tuple[Result, TestScore]:
    """One run of optimiser ``name`` with ``seed`` on the training problem and its static
    gains' score on the held-out test drives (and the seconds both took)."""
    result = registry.create(name, **options).optimize(_problem(settings), budget, seed)
    return result, _scorer(settings).score(result.gains)


@_timed
def score_constant(settings: ProblemSettings, adaptive_test: tuple[int, float],
                   gains: np.ndarray) -> AdaptiveScore:
    """Static gains held on the held-out changing drives (and seconds)."""
    return _adaptive(settings, *adaptive_test).score_constant(gains)


@_timed
def score_policy(settings: ProblemSettings, adaptive_test: tuple[int, float], policy: Any,
                 initial_gains: np.ndarray) -> AdaptiveScore:
    """A policy adapting on the held-out changing drives (and seconds)."""
    return _adaptive(settings, *adaptive_test).score_policy(policy, initial_gains)


@_timed
def score_oracle_drive(settings: ProblemSettings, adaptive_test: tuple[int, float],
                       grid: np.ndarray, seed: int) -> DriveResult:
    """One changing drive of the hindsight oracle
    (:meth:`optimizers.adaptive.AdaptiveTest.oracle_drive`) (and seconds)."""
    return _adaptive(settings, *adaptive_test).oracle_drive(grid, seed)


@_timed
def score_kalman(settings: ProblemSettings) -> Any:
    """The Kalman smoother's reference row on the test drives (and seconds)."""
    from optimizers.reference import kalman_reference

    return kalman_reference(_scorer(settings))


@_timed
def score_structures(settings: ProblemSettings, name: str, gains: np.ndarray,
                     check_drives: int) -> Any:
    """The tyre-force and calibrated rows (:func:`optimizers.structures.score_structures`)
    about observer winner ``name``'s ``gains`` (and seconds)."""
    from optimizers import structures

    return structures.score_structures(settings, _scorer(settings), name, gains,
                                       check_drives=check_drives)
