"""Command line of the streaming runtime: CSV accelerations in, CSV road out."""

from __future__ import annotations

import argparse
import csv
import io
import sys
from collections.abc import Iterator
from typing import TextIO

import numpy as np

from road_env.gainfile import read_gain_file
from road_env.runtime.recoverer import BadSampleError, StreamingRecoverer

DESCRIPTION = """\
Recover the road profile from a stream of accelerometer samples, with the gains, vehicle
model, sample rate and high-pass of a gain file (road_env.gainfile): the observer's, or for
a file with "method": "tyre-force" the tyre-force recovery (both accelerometers). Reads and
writes in blocks: works on pipes and on files larger than memory.

input CSV: a header line, then one sample per line. Columns (by name, any order; other
  columns are ignored):
    time            s, advancing by 1 / sample_rate_hz of the gain file (+- --rate-tolerance)
    sprung_accel    m/s^2, if the gain file's sensor set is "sprung" or "both"
    unsprung_accel  m/s^2, if it is "unsprung" or "both"
    speed           m/s, only for gain files with an adaptive policy
output CSV: header "time,road", then one row per road sample: time (s) is the time of the
  road sample the row describes, road (m) its high-passed elevation; numbers in the
  shortest form that reads back exactly. In the default
  linear-phase mode the row for time t is written once the input reaches
  t + latency (the gain file's filter.latency_samples / sample_rate_hz); at the end of
  the input the last rows are completed by holding the last recovered value. In causal
  mode every input line gives its row at once.

bad samples (an empty, non-numeric, NaN or infinite value, a line with the wrong number of
  fields, time not advancing by one sample interval): by default the runtime writes every
  row produced before the bad line, reports the line on stderr and exits with status 3.
  With --on-bad hold it repairs the sample (last good value of each column, expected time)
  and reports the count of repaired samples on stderr at the end.

exit status: 0 done; 2 bad arguments, gain file or header; 3 bad sample.
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m road_env.runtime", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--gains", required=True, metavar="FILE",
                        help="gain file (JSON, format road-env-gains)")
    parser.add_argument("--input", default="-", metavar="CSV|-",
                        help="input CSV file, or - for standard input (default)")
    parser.add_argument("--output", default="-", metavar="CSV|-",
                        help="output CSV file, or - for standard output (default)")
    parser.add_argument("--on-bad", choices=("raise", "hold"), default="raise",
                        help="what a bad sample does: stop with an error (default) or be "
                             "repaired by holding the last good value")
    parser.add_argument("--rate-tolerance", type=float, default=0.01, metavar="FRACTION",
                        help="relative tolerance on each time step against 1 / sample rate "
                             "(default 0.01)")
    parser.add_argument("--block-rows", type=int, default=65536, metavar="N",
                        help="lines read and processed per block (default 65536)")
    parser.add_argument("--resume", metavar="STATE",
                        help="continue a stream from a state saved with --save-state: the "
                             "input (with its header line) holds the samples after the saved "
                             "ones; the output gets no header, so it can be appended to the "
                             "first run's; the saved --on-bad and --rate-tolerance apply")
    parser.add_argument("--save-state", metavar="STATE",
                        help="at the end of the input save the state (JSON, atomic) instead "
                             "of completing the last rows, so a later run can --resume")
    parser.add_argument("--quiet", action="store_true", help="no summary on stderr")
    return parser


def read_blocks(stream: TextIO, block_rows: int) -> Iterator[list[str]]:
    """Lines of ``stream`` in lists of up to ``block_rows``."""
    block: list[str] = []
    for line in stream:
        block.append(line)
        if len(block) == block_rows:
            yield block
            block = []
    if block:
        yield block


def parse_block(lines: list[str], columns: list[int], n_fields: int, first_line: int,
                strict: bool) -> tuple[np.ndarray, np.ndarray, dict[int, str]]:
    """Numbers of the wanted ``columns`` of CSV ``lines``.

    Fast path: one ``numpy.loadtxt`` call when every line has ``n_fields`` fields. Otherwise
    line by line: blank lines are skipped, a bad line becomes a row of NaN (the recoverer
    holds or rejects it) and is reported in ``problems`` (line number to problem); with
    ``strict`` parsing stops at the first bad line.

    Returns
    -------
    values : numpy.ndarray
        ``(rows, len(columns))``.
    line_numbers : numpy.ndarray
        The input line of every row.
    problems : dict
        Line number to what is wrong with it.
    """
    text = "".join(lines)
    if text.count(",") == (n_fields - 1) * len(lines):
        try:
            values = np.loadtxt(io.StringIO(text), delimiter=",", usecols=columns, ndmin=2,
                                dtype=float, comments=None)
            if values.shape[0] == len(lines):
                return values, first_line + np.arange(len(lines)), {}
        except ValueError:
            pass
    rows, numbers, problems = [], [], {}
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        fields = line.rstrip("\r\n").split(",")
        row = [np.nan] * len(columns)
        if len(fields) != n_fields:
            problems[first_line + k] = f"{len(fields)} fields, the header has {n_fields}"
        else:
            try:
                row = [float(fields[c]) for c in columns]
            except ValueError:
                problems[first_line + k] = "a field is not a number"
        rows.append(row)
        numbers.append(first_line + k)
        if strict and problems:
            break
    values = np.array(rows, dtype=float).reshape(-1, len(columns))
    return values, np.array(numbers, dtype=int), problems


def write_rows(stream: TextIO, rows: np.ndarray) -> None:
    """``time,road`` lines, each number the shortest text that reads back exactly (repr)."""
    if rows.shape[0]:
        stream.write(("%r,%r\n" * rows.shape[0]) % tuple(rows.ravel().tolist()))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.block_rows < 1:
        print("error: --block-rows must be at least 1", file=sys.stderr)
        return 2
    try:
        gain_file = read_gain_file(args.gains)
        if args.resume:
            recoverer = StreamingRecoverer.from_state(gain_file, args.resume)
        else:
            recoverer = StreamingRecoverer(gain_file, on_bad=args.on_bad,
                                           rate_tolerance=args.rate_tolerance)
    except (OSError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    source = sys.stdin if args.input == "-" else open(args.input, newline="")
    sink = sys.stdout if args.output == "-" else open(args.output, "w", newline="")
    try:
        return _run(recoverer, source, sink, args)
    finally:
        if source is not sys.stdin:
            source.close()
        if sink is not sys.stdout:
            sink.close()
        else:
            sink.flush()


def _run(recoverer: StreamingRecoverer, source: TextIO, sink: TextIO,
         args: argparse.Namespace) -> int:
    header_line = source.readline()
    header = [name.strip() for name in next(csv.reader([header_line], skipinitialspace=True),
                                             [])]
    wanted = ["time", *recoverer.columns] + (["speed"] if recoverer.policy is not None else [])
    missing = [name for name in wanted if name not in header]
    if missing:
        print(f"error: {args.input}: the header lacks column(s) {', '.join(missing)} "
              f"(it has {', '.join(header) or 'nothing'})", file=sys.stderr)
        return 2
    columns = [header.index(name) for name in wanted]
    n_sensors = len(recoverer.columns)
    strict = recoverer.on_bad == "raise"
    if not args.resume:
        sink.write("time,road\n")
    line_number = 2
    for lines in read_blocks(source, args.block_rows):
        values, numbers, problems = parse_block(lines, columns, len(header), line_number,
                                                strict)
        speed = values[:, 1 + n_sensors] if recoverer.policy is not None else None
        block_start = recoverer.n_samples
        try:
            rows = recoverer.push(values[:, 1:1 + n_sensors], values[:, 0], speed)
        except BadSampleError as error:
            write_rows(sink, error.rows)
            line = int(numbers[error.index - block_start])
            detail = problems.get(line, error.reason)
            print(f"error: {args.input}: line {line}: {detail}", file=sys.stderr)
            sink.flush()
            return 3
        write_rows(sink, rows)
        line_number += len(lines)
    if args.save_state:
        recoverer.save_state(args.save_state)
    else:
        write_rows(sink, recoverer.finish())
    if not args.quiet:
        print(f"road_env.runtime: {recoverer.n_samples} samples in, {recoverer.n_rows} rows "
              f"out, {recoverer.repaired} repaired, {recoverer.switches} gain switches, "
              f"latency {recoverer.latency_s:g} s", file=sys.stderr)
    return 0
