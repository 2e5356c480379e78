"""Progress of a long job, weighted by cost, honest on a terminal and in a log file.

A job is a sequence of *stages* (an optimiser run, a training, a scoring, the figures)
whose costs are known in advance in any common unit, best estimated seconds. The bar's
fraction is the cost done over the total cost, so its ETA holds when the costs are
proportional to time, whatever the number of stages of each kind.

* When the stream is a terminal and ``tqdm`` is installed: one bar, refreshed at least
  every second, with the current stage after it.
* Otherwise (a log file, CI, a pipe): one plain line per finished stage, with the elapsed
  time, the fraction done, the ETA and the stage's message, and a heartbeat line naming
  the running stage whenever ``heartbeat_s`` (5 s) pass without a line.
* ``quiet=True``: nothing at all.

Only the standard library is needed (``tqdm`` is optional).

Examples
--------
>>> import io
>>> log = io.StringIO()
>>> with Progress(3.0, label="demo", stream=log, terminal=False) as progress:
...     with progress.stage("first", cost=1.0) as stage:
...         stage.done("first: best 0.5")
...     with progress.stage("second", cost=2.0):
...         progress.advance(1.0)  # part of the stage's cost, as it goes
>>> lines = log.getvalue().splitlines()
>>> [line.split("]", 1)[1].split()[0] for line in lines]
['33%', '100%', '100%']
>>> lines[0].endswith("first: best 0.5"), lines[1].endswith("second"), "done in" in lines[2]
(True, True, True)
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TextIO

__all__ = ["Plan", "PlannedStage", "Progress", "Stage"]


def _seconds(value: float) -> str:
    """``12.3 s``, ``4 min 05 s``: a duration for people."""
    if value < 60:
        return f"{value:.1f} s"
    minutes, seconds = divmod(round(value), 60)
    return f"{minutes} min {seconds:02d} s"


class Stage:
    """One stage of a :class:`Progress` (made by :meth:`Progress.stage`)."""

    def __init__(self, progress: Progress, message: str, cost: float) -> None:
        self._progress = progress
        self.message = message
        self.cost = float(cost)
        self.spent = 0.0
        self.result_message: str | None = None

    def advance(self, cost: float) -> None:
        """Count ``cost`` of this stage as done (never beyond the stage's cost)."""
        cost = min(max(float(cost), 0.0), self.cost - self.spent)
        self.spent += cost
        self._progress._add(cost)

    def status(self, message: str) -> None:
        """What the stage is doing now (the bar's text, the next heartbeat line)."""
        self.message = message
        self._progress._set_status(message)

    def done(self, message: str) -> None:
        """The line to print when the stage ends (its result, e.g. the best penalty)."""
        self.result_message = message


class Progress:
    """Progress over a total cost, as a bar on a terminal or as lines in a log.

    Parameters
    ----------
    total : float
        Total cost of the job, in the unit of the stages' costs (best: estimated seconds).
    label : str
        Short name of the job, at the start of the bar.
    quiet : bool
        Print nothing.
    stream : file-like, optional
        Where to write; ``sys.stderr`` by default.
    terminal : bool, optional
        Draw a bar (True) or plain lines (False); by default a bar when ``stream`` is a
        terminal and ``tqdm`` imports.
    heartbeat_s : float
        In line mode, the longest time without a line: a heartbeat line names the running
        stage when nothing else was printed for this long.

    Notes
    -----
    Use it as a context manager, or call :meth:`close`: it stops the heartbeat thread and
    prints the final line. Costs are clipped so the fraction never passes 100 %.
    """

    def __init__(self, total: float, *, label: str = "", quiet: bool = False,
                 stream: TextIO | None = None, terminal: bool | None = None,
                 heartbeat_s: float = 5.0) -> None:
        if not total > 0:
            raise ValueError(f"Progress total must be positive, got {total!r}")
        if not heartbeat_s > 0:
            raise ValueError(f"Progress heartbeat_s must be positive, got {heartbeat_s!r}")
        self.total = float(total)
        self.label = label
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.heartbeat_s = float(heartbeat_s)
        self.done_cost = 0.0
        self.started = time.perf_counter()
        self._status = ""
        self._stage: Stage | None = None
        self._lock = threading.RLock()
        self._last_line = self.started
        self._stop = threading.Event()
        self._closed = False
        self._bar = None
        if terminal is None:
            isatty = getattr(self.stream, "isatty", None)
            terminal = bool(isatty and isatty())
        if terminal and not quiet:
            try:
                from tqdm import tqdm
            except ImportError:  # plain lines without tqdm
                terminal = False
            else:
                self._bar = tqdm(total=self.total, desc=label or None, file=self.stream,
                                 dynamic_ncols=True, unit="s", leave=True,
                                 # The mean rate of the whole run: costs are weighted.
                                 smoothing=0.0,
                                 bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                                            "[{elapsed}<{remaining}] {postfix}")
        self.terminal = bool(terminal)
        self._thread = None
        if not quiet:
            self._thread = threading.Thread(target=self._beat, daemon=True,
                                            name="road_env.progress")
            self._thread.start()

    # -- reading ------------------------------------------------------------------------
    @property
    def elapsed(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.started

    @property
    def fraction(self) -> float:
        """Cost done over the total cost, in [0, 1]."""
        return min(self.done_cost / self.total, 1.0)

    @property
    def eta(self) -> float | None:
        """Seconds left at the rate so far (None before any cost is done)."""
        if self.done_cost <= 0:
            return None
        return self.elapsed * (self.total - self.done_cost) / self.done_cost

    # -- reporting ----------------------------------------------------------------------
    @contextmanager
    def stage(self, message: str, cost: float) -> Iterator[Stage]:
        """A stage of ``cost``: its status while it runs, the rest of its cost, and a line,
        when it ends.

        Inside, :meth:`Stage.advance` (or :meth:`advance`) counts parts of ``cost`` as they
        are done and :meth:`Stage.done` sets the line printed at the end (``message`` by
        default).
        """
        stage = Stage(self, message, cost)
        previous, self._stage = self._stage, stage
        self._set_status(message)
        try:
            yield stage
        finally:
            self._stage = previous
            stage.advance(stage.cost)  # what the stage did not count itself
            self.line(stage.result_message or stage.message)

    def advance(self, cost: float) -> None:
        """Count ``cost`` of the running stage as done (of the whole job outside stages)."""
        if self._stage is not None:
            self._stage.advance(cost)
        else:
            self._add(cost)

    def status(self, message: str) -> None:
        """What the job is doing now (the bar's text, the next heartbeat line)."""
        self._set_status(message)

    def estimate(self, done: float, total: float) -> None:
        """Replace the cost done and the total with new estimates (e.g. the seconds the
        finished work took, and those plus the seconds estimated for the rest)."""
        with self._lock:
            self.total = max(float(total), float(done), 1e-12)
            self.done_cost = min(max(float(done), 0.0), self.total)
            if self._bar is not None:
                self._bar.total = self.total
                self._bar.n = self.done_cost
                self._bar.refresh()

    def line(self, message: str) -> None:
        """A line now, in line mode (on a terminal the bar's text shows it instead)."""
        if self.quiet:
            return
        with self._lock:
            if self._bar is not None:
                self._bar.set_postfix_str(message, refresh=True)
                return
            self._write(message)

    def close(self) -> None:
        """Stop the heartbeat and leave the bar, or write the last line."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        with self._lock:
            if self._bar is not None:
                self._bar.close()
                self._bar = None
            elif not self.quiet and not self._closed:
                self._write(f"done in {_seconds(self.elapsed)}")
            self._closed = True

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- inside -------------------------------------------------------------------------
    def _add(self, cost: float) -> None:
        with self._lock:
            cost = min(cost, self.total - self.done_cost)
            if cost <= 0:
                return
            self.done_cost += cost
            if self._bar is not None:
                self._bar.update(cost)

    def _set_status(self, message: str) -> None:
        with self._lock:
            self._status = message
            if self._bar is not None:
                self._bar.set_postfix_str(message, refresh=False)

    def _write(self, message: str) -> None:
        eta = self.eta
        head = f"{self.label}: " if self.label else ""
        left = f"ETA {_seconds(eta)}" if eta is not None and self.fraction < 1 else ""
        self.stream.write(f"{head}[{_seconds(self.elapsed):>11}] {100 * self.fraction:3.0f}% "
                          f"{left:<16} {message}\n")
        self.stream.flush()
        self._last_line = time.perf_counter()

    def _beat(self) -> None:
        """Refresh the bar every second, or write a heartbeat line when the log is quiet."""
        while not self._stop.wait(1.0 if self._bar is not None else
                                  min(1.0, self.heartbeat_s / 5)):
            with self._lock:
                if self._bar is not None:
                    self._bar.refresh()
                elif time.perf_counter() - self._last_line >= self.heartbeat_s:
                    self._write(f"... {self._status or 'working'}")


class PlannedStage:
    """A running stage of a :class:`Plan` (made by :meth:`Plan.stage`)."""

    def __init__(self, plan: Plan, kind: str, estimate: float) -> None:
        self._plan = plan
        self.kind = kind
        self.estimate = estimate
        self.started = time.perf_counter()
        self.fraction = 0.0
        self.result_message: str | None = None

    def advance_to(self, fraction: float) -> None:
        """The stage is ``fraction`` (0-1) done: the bar moves, and past 10 % the time so
        far corrects the estimate of this stage and of the stages of its kind still to run."""
        self.fraction = min(max(float(fraction), self.fraction), 1.0)
        self._plan._update(self)

    def status(self, message: str) -> None:
        """What the stage is doing now (the bar's text, the next heartbeat line)."""
        self._plan.progress.status(message)

    def done(self, message: str) -> None:
        """The line to print when the stage ends (its result, e.g. the best penalty)."""
        self.result_message = message


class Plan:
    """Stages of known kinds with estimated seconds, on a :class:`Progress` whose total is
    re-estimated from the time the finished stages took.

    Stages of one kind (``"optimiser run"``, ``"training step"``) share a correction: when a
    stage of a kind ends, the remaining stages of that kind are re-estimated by the ratio of
    the measured to the estimated seconds of its finished ones, so a cost model that was
    off by a factor is right after the first stage of each kind, and the ETA holds.

    Parameters
    ----------
    stages : sequence of (str, float)
        ``(kind, estimated seconds)`` of every stage of the job, in any order; a stage of a
        kind that is run takes the first planned estimate of that kind still unused.
    **progress
        Keyword arguments of :class:`Progress` (``label``, ``quiet``, ``stream``, ...).

    Examples
    --------
    >>> import io
    >>> log = io.StringIO()
    >>> with Plan([("eval", 0.01), ("eval", 0.01)], stream=log, terminal=False) as plan:
    ...     for seed in range(2):
    ...         with plan.stage("eval", f"seed {seed}") as stage:
    ...             stage.done(f"seed {seed}: best 0.{seed}")
    >>> log.getvalue().splitlines()[1].endswith("seed 1: best 0.1")
    True
    """

    def __init__(self, stages: Sequence[tuple[str, float]] = (), **progress: object) -> None:
        self._planned: dict[str, list[float]] = {}
        #: Measured and estimated seconds of the finished stages, by kind.
        self._measured: dict[str, float] = {}
        self._estimated: dict[str, float] = {}
        self._finished = 0.0  # measured seconds of all finished stages
        self._in_flight = 0.0  # seconds of stages running elsewhere, counted until they end
        self.progress = Progress(1.0, **progress)  # type: ignore[arg-type]
        self.add(stages)

    def add(self, stages: Sequence[tuple[str, float]]) -> None:
        """Plan more ``(kind, estimated seconds)`` stages (e.g. once their costs are known)."""
        for kind, seconds in stages:
            self._planned.setdefault(kind, []).append(max(float(seconds), 0.0))
        self._estimate()

    def _estimate(self) -> None:
        """The progress from the finished stages, those in flight and the plan's rest."""
        done = self._finished + self._in_flight
        self.progress.estimate(done, max(self._finished + self._remaining(), done))

    def _factor(self, kind: str, running: tuple[float, float] = (0.0, 0.0)) -> float:
        """Measured over estimated seconds of ``kind`` so far (with ``running``, the
        (expected, estimated) seconds of its running stage); 1 before any."""
        estimated = self._estimated.get(kind, 0.0) + running[1]
        measured = self._measured.get(kind, 0.0) + running[0]
        return measured / estimated if estimated > 0 and measured > 0 else 1.0

    def _remaining(self, stage: PlannedStage | None = None,
                   running: tuple[float, float] = (0.0, 0.0)) -> float:
        return sum(self._factor(kind, running if stage and kind == stage.kind else (0, 0))
                   * sum(left) for kind, left in self._planned.items())

    def _update(self, stage: PlannedStage) -> None:
        spent = time.perf_counter() - stage.started
        expected = stage.estimate * self._factor(stage.kind)
        running = (0.0, 0.0)
        if stage.fraction >= 0.1:  # enough of the stage to trust its own rate
            expected = spent / stage.fraction
            running = (expected, stage.estimate)
        done = self._finished + stage.fraction * expected
        left = (1.0 - stage.fraction) * expected
        self.progress.estimate(done, done + left + self._remaining(stage, running))

    @contextmanager
    def stage(self, kind: str, message: str) -> Iterator[PlannedStage]:
        """Run the next planned stage of ``kind``; ``message`` is its status while it runs
        and its line when it ends (unless :meth:`PlannedStage.done` sets another)."""
        left = self._planned.get(kind, [])
        estimate = left.pop(0) if left else 0.0
        stage = PlannedStage(self, kind, estimate)
        self.progress.status(message)
        try:
            yield stage
        finally:
            spent = time.perf_counter() - stage.started
            self._measured[kind] = self._measured.get(kind, 0.0) + spent
            self._estimated[kind] = self._estimated.get(kind, 0.0) + estimate
            self._finished += spent
            self._estimate()
            self.progress.line(stage.result_message or message)

    def record(self, kind: str, message: str, seconds: float) -> None:
        """The next planned stage of ``kind`` ran elsewhere (another process) and took
        ``seconds``: counted as done and corrected like a stage run here, ``message`` its
        line.

        With stages running side by side the seconds done pass the wall seconds, so the
        fraction and the ETA (seconds done per wall second) stay true.
        """
        left = self._planned.get(kind, [])
        estimate = left.pop(0) if left else 0.0
        spent = max(float(seconds), 0.0)
        self._measured[kind] = self._measured.get(kind, 0.0) + spent
        self._estimated[kind] = self._estimated.get(kind, 0.0) + estimate
        self._finished += spent
        self._in_flight = max(self._in_flight - spent, 0.0)  # that much was this stage's
        self._estimate()
        self.progress.line(message)

    def in_flight(self, seconds: float) -> None:
        """Stages are running elsewhere and have spent about ``seconds`` (process-seconds,
        summed over the processes) so far: counted as done for now, so the ETA does not
        grow while nothing has finished; a :meth:`record` then counts its stage's seconds
        as finished and takes them off the work in flight. At most the rest of the plan
        is counted."""
        self._in_flight = min(max(float(seconds), 0.0), self._remaining())
        self._estimate()

    def count(self, seconds: float) -> None:
        """Count ``seconds`` of work done outside any stage (a setup) as done."""
        self._finished += max(float(seconds), 0.0)
        self._estimate()

    def drop(self, kind: str) -> None:
        """Drop the next planned stage of ``kind`` (it will not run, e.g. its result was
        known already)."""
        left = self._planned.get(kind, [])
        if left:
            left.pop(0)
            self._estimate()

    def close(self) -> None:
        """Close the progress (see :meth:`Progress.close`)."""
        self.progress.close()

    def __enter__(self) -> Plan:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
