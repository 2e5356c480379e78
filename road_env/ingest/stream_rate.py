"""The runtime command line's ``--rate``: run a gain file on input at another rate.

``--rate file`` (the default) keeps the gain file's rate (other input is refused, as
before); ``--rate HZ`` states the input's rate; ``--rate auto`` measures it from the first
lines of the input (:func:`road_env.ingest.clock.median_rate` of up to :data:`SNIFF_LINES`
lines, which are then read again by the run: pipes work). Either way an irregular clock
(a phone's) is put on a uniform one in the stream
(:class:`road_env.ingest.stream_clock.ClockingRecoverer`).
:func:`road_env.ingest.rate.plan_rate` then chooses between discretising the file for that
rate and converting the input to the file's rate.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterator
from typing import Any, TextIO

import numpy as np

from road_env.gainfile import GainFile
from road_env.ingest.clock import median_rate
from road_env.ingest.decimate import ResamplingRecoverer
from road_env.ingest.rate import RatePlan, check_rate, plan_rate
from road_env.ingest.stream_clock import ClockingRecoverer
from road_env.runtime.recoverer import StreamingRecoverer

__all__ = ["SNIFF_LINES", "ReplayStream", "adapt_rate", "parse_rate", "recoverer_for_rate",
           "sniff_rate"]

#: Lines read to measure the input's rate.
SNIFF_LINES = 4096
#: A clock whose steps stray from their median by more than this fraction is irregular.
IRREGULAR = 0.01
_MAX_LINE = 1 << 20


def parse_rate(text: str) -> str | float:
    """``--rate``'s value: ``"file"``, ``"auto"`` or a rate in Hz within the supported range
    (ValueError otherwise)."""
    if text in ("file", "auto"):
        return text
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--rate takes file, auto or a rate in Hz, got {text!r}") from None
    return check_rate(value, "--rate")


class ReplayStream:
    """``lines`` already read, then the rest of ``source``: ``readline`` and iteration."""

    def __init__(self, lines: list[str], source: TextIO) -> None:
        self._lines = lines
        self._source = source

    def readline(self, limit: int = -1) -> str:
        if self._lines:
            return self._lines.pop(0)
        return self._source.readline(limit)

    def __iter__(self) -> Iterator[str]:
        while self._lines:
            yield self._lines.pop(0)
        yield from self._source


def sniff_rate(source: TextIO, name: str) -> tuple[float, ReplayStream, bool]:
    """The input's sample rate (:func:`median_rate` of its first lines, the nearest
    integer when within 1 %), a stream that reads those lines again, and whether the
    clock is irregular (a step off the median by over 1 %, or not advancing). ValueError
    naming the input when it cannot tell."""
    lines = []
    for _ in range(SNIFF_LINES + 1):
        line = source.readline(_MAX_LINE)
        if not line:
            break
        lines.append(line)
    replay = ReplayStream(list(lines), source)
    if not lines:
        raise ValueError(f"{name}: empty input, no header line")
    header = [field.strip() for field in next(csv.reader([lines[0]]), [])]
    if "time" not in header:
        raise ValueError(f"{name}: line 1: --rate auto needs a time column (the header "
                         f"has {', '.join(header) or 'nothing'})")
    column = header.index("time")
    times = []
    for line in lines[1:]:
        fields = line.split(",")
        try:
            times.append(float(fields[column]))
        except (ValueError, IndexError):
            continue  # the run reports bad lines; the median ignores them
    all_steps = np.diff(np.asarray(times))
    steps = all_steps[np.isfinite(all_steps) & (all_steps > 0)]
    if steps.size < 2:
        raise ValueError(f"{name}: --rate auto found fewer than 3 increasing times in the "
                         f"first {len(lines)} lines; give --rate HZ")
    median = float(np.median(steps))
    rate = median_rate(np.asarray(times))
    # 999.9999999 Hz from rounded times is 1000 Hz; a jittered 99.96 Hz is a 100 Hz clock.
    rounded = round(rate)
    if rounded and abs(rate - rounded) <= IRREGULAR * rate:
        rate = float(rounded)
    if not math.isfinite(rate):
        raise ValueError(f"{name}: --rate auto cannot tell the rate")
    irregular = bool(np.any(~(all_steps > 0))
                     or np.any(np.abs(steps - median) > IRREGULAR * median))
    return check_rate(rate, f"{name}: --rate auto measured the input rate"), replay, \
        irregular


def recoverer_for_rate(gain_file: GainFile, input_rate_hz: float, *, irregular: bool = False,
                       **options: Any) -> tuple[Any, RatePlan]:
    """A recoverer that runs ``gain_file`` on input at ``input_rate_hz``, as the runtime's
    ``--rate`` does, and the plan behind it (its ``message`` the warning, if any).

    :class:`StreamingRecoverer` of the file or of :meth:`GainFile.at_rate`, or a
    :class:`ResamplingRecoverer` in front of it; with ``irregular`` a
    :class:`ClockingRecoverer` in front of that. ``options`` go to the
    :class:`StreamingRecoverer` (``on_bad``, ``max_accel``, ...). Same ``push`` /
    ``finish`` interface whichever it is.
    """
    plan = plan_rate(gain_file, input_rate_hz)
    recoverer: Any = StreamingRecoverer(plan.gain_file, **options)
    if plan.converts:
        recoverer = ResamplingRecoverer(recoverer, plan.up, plan.down)
    if irregular:
        recoverer = ClockingRecoverer(recoverer, options.get("max_gap_s", 0.5))
    return recoverer, plan


def adapt_rate(rate: str | float, source: TextIO, name: str, recoverer: StreamingRecoverer,
               resumed: bool, saving: bool, say: Callable[[str], None]
               ) -> tuple[TextIO | ReplayStream, object, RatePlan | None]:
    """The stream and recoverer for ``--rate``; ``say`` prints the plan's warning.

    The new recoverer has the options of ``recoverer`` (``on_bad``, tolerances). A
    resumed stream keeps its saved rate (``--resume`` with another rate is refused), and
    a resampled one cannot be saved (``saving``: ``--save-state``).
    """
    if rate == "file":
        return source, recoverer, None
    given = rate
    rate, stream, irregular = sniff_rate(source, name)
    if given != "auto":
        rate = float(given)
    plan = plan_rate(recoverer.gain_file, float(rate))
    if plan.gain_file is recoverer.gain_file and not plan.converts and not irregular:
        return stream, recoverer, plan
    if resumed:
        raise ValueError(f"--resume: the saved state is at the gain file's "
                         f"{recoverer.fs:g} Hz; the input is at {plan.input_rate_hz:g} Hz")
    if saving and plan.converts:
        raise ValueError("--save-state: a stream resampled to the gain file's rate cannot "
                         "be saved; run without --save-state")
    if recoverer.airborne_column and (plan.converts or irregular):
        raise ValueError("--airborne-column: not on a stream resampled or put on a uniform "
                         "clock (--rate); run at the gain file's rate, or without the column")
    options = {"on_bad": recoverer.on_bad, "rate_tolerance": recoverer.rate_tolerance,
               "max_accel": recoverer.max_accel, "max_gap_s": recoverer.max_gap_s,
               "bridge": recoverer.bridge, "airborne_column": recoverer.airborne_column}
    adapted: Any = StreamingRecoverer(plan.gain_file, **options)
    if plan.converts:
        adapted = ResamplingRecoverer(adapted, plan.up, plan.down)
    if irregular:
        if saving:
            raise ValueError("--save-state: a stream put on a uniform clock cannot be "
                             "saved; run without --save-state")
        adapted = ClockingRecoverer(adapted, recoverer.max_gap_s)
        say(f"road_env.runtime: {name}: an irregular clock; the samples are put on a "
            f"uniform {plan.input_rate_hz:g} Hz clock (cubic interpolation at their times)")
    if plan.message:
        say(f"warning: {plan.message}")
    return stream, adapted, plan
