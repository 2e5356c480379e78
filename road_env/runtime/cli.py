"""Command line of the streaming runtime: CSV accelerations in, CSV road out.

``--help`` (:data:`DESCRIPTION`) documents the columns, the bound on |acceleration|
(``--max-accel``, 1000 m/s^2 by default), the repairs of ``--on-bad hold`` and the exit
statuses: 0 done, 2 bad arguments or files, 3 bad data, 4 I/O error (a closed output pipe
ends quietly). Every failure is one line on stderr naming the file and the field, or the
line and the column; the output file is replaced only when the run ends.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
from typing import TextIO

import numpy as np

from road_env.cli_support import (
    MAX_HEADER_CHARS,
    Output,
    UsageError,
    parse_block,
    read_blocks,
    read_header,
    refuse_overwrite,
    say,
)
from road_env.cli_support import error as _error
from road_env.cli_support import open_text as _open_input
from road_env.csv_format import rows_text
from road_env.gainfile import read_gain_file
from road_env.ingest.stream_rate import adapt_rate, parse_rate
from road_env.runtime.recoverer import (
    DEFAULT_MAX_ACCEL,
    DEFAULT_MAX_GAP_S,
    BadSampleError,
    StreamingRecoverer,
)

__all__ = ["DESCRIPTION", "MAX_BLOCK_ROWS", "MAX_HEADER_CHARS", "UsageError", "build_parser",
           "main", "parse_block", "read_blocks", "write_rows"]

DESCRIPTION = """\
Recover the road profile from a stream of accelerometer samples, with the gains, vehicle
model, sample rate and high-pass of a gain file (road_env.gainfile): the observer's, or for
a file with "method": "tyre-force" the tyre-force recovery (both accelerometers). Reads and
writes in blocks: works on pipes and on files larger than memory.

input CSV: UTF-8 (a byte-order mark is allowed), a header line, then one sample per line.
  Columns (by name, any order; other columns are ignored):
    time            s, advancing by 1 / sample_rate_hz of the gain file (+- --rate-tolerance);
                    with --rate auto|HZ any rate of 50-5000 Hz and an irregular clock
    sprung_accel    m/s^2, if the gain file's sensor set is "sprung" or "both"
    unsprung_accel  m/s^2, if it is "unsprung" or "both"
    speed           m/s, only for gain files with an adaptive policy (ignored otherwise)
output CSV: header "time,road", then one row per road sample: time (s) is the time of the
  road sample the row describes, road (m) its high-passed elevation; numbers in the
  shortest form that reads back exactly; every row finite. With --airborne-column the
  header is "time,road,airborne" and each row ends in 1 where the wheel was airborne
  (with a 4 ms margin), else 0.

lift-off: with both accelerometers in the linear-phase mode (tyre-force files, observer
  files of sensor set "both") the samples where the tyre leaves the road are found from
  the accelerations (the tyre force estimate at minus the static load) and the recovered
  road over them is bridged before the high-pass, with no added latency; the summary
  gives their share. Nothing changes where no sample is airborne. With the body sensor
  only (or the causal mode, or a Kalman file) there is no lift-off test. In the default
  linear-phase mode the row for time t is written once the input reaches
  t + latency (the gain file's filter.latency_samples / sample_rate_hz); at the end of
  the input the last rows are completed by holding the last recovered value. In causal
  mode every input line gives its row at once. --output FILE is written to a temporary
  file beside FILE and moved into place when the run ends (status 0 or 3): an existing
  FILE is untouched by a run that fails on its arguments, header or I/O. Standard output
  gets nothing before the header and the first block of lines were read and checked.

bad samples: an empty, non-numeric (or not UTF-8), NaN or infinite value; an acceleration
  beyond +-max-accel (a physical bound, 1000 m/s^2 by default, about 100 g); a speed
  outside 0..400 m/s; a line with the wrong number of fields; a time not advancing by one
  sample interval. By default (--on-bad raise) the runtime writes every row produced
  before the bad line, reports the line (file, line number, column) on stderr and exits
  with status 3. The rows the linear-phase filter still holds are then completed as at
  the end of a stream, or, with --save-state, kept in the saved state instead: fix the
  line and run again with --resume STATE on the header plus the lines from the bad one
  on, and the two outputs together are the rows of one run on the fixed input (the same
  times; values to rounding, ~1e-15 m, where the blocks are cut elsewhere).
  With --on-bad hold the runtime repairs and counts (summary on stderr, per kind):
    a bad value                 the last good value of its column ("held values")
    a time repeating the last   the line is dropped ("dropped duplicates")
    a gap of whole intervals    filled at the expected clock with the held values, up to
                                --max-gap seconds ("filled samples" in "filled gaps"),
                                then on at the input's own times
    any other bad time          the expected time ("replaced times")
  but a clock that does not match the gain file's rate (4 lines in a row needing a time
  repair) is refused with status 3, not repaired line by line.

exit status:
  0  done
  2  bad arguments or files: options, a missing or unreadable --input, an --output
     directory that does not exist, --input and --output the same file, a bad gain
     file or state file (the message names the file and the field), a bad header
  3  bad data: a bad line (the message names the file, the line and the column)
  4  I/O error while reading or writing (a full disk, /dev/full); a closed output pipe
     (as with | head) ends quietly, without a message
  130 interrupted (Ctrl-C)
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
    parser.add_argument("--max-accel", type=float, default=DEFAULT_MAX_ACCEL, metavar="M/S2",
                        help="physical bound on |acceleration|: a larger value is a bad "
                             f"sample, like NaN (default {DEFAULT_MAX_ACCEL:g} m/s^2)")
    parser.add_argument("--max-gap", type=float, default=DEFAULT_MAX_GAP_S, metavar="SECONDS",
                        help="longest gap in the input's times that --on-bad hold fills "
                             f"(default {DEFAULT_MAX_GAP_S:g} s)")
    parser.add_argument("--block-rows", type=int, default=65536, metavar="N",
                        help="lines read and processed per block (default 65536, at most "
                             "4194304)")
    parser.add_argument("--resume", metavar="STATE",
                        help="continue a stream from a state saved with --save-state: the "
                             "input (with its header line) holds the samples after the saved "
                             "ones; the output gets no header, so it can be appended to the "
                             "first run's; the saved --on-bad, --rate-tolerance, --max-accel "
                             "and --max-gap apply")
    parser.add_argument("--save-state", metavar="STATE",
                        help="at the end of the input, or at a bad line (status 3), save the "
                             "state (JSON, atomic) instead of completing the last rows, so a "
                             "later run can --resume")
    parser.add_argument("--rate", default="file", metavar="file|auto|HZ",
                        help="the input's sample rate: the gain file's (default; other "
                             "input is refused), auto (measured from the first lines) or HZ; "
                             "the file then runs at that rate (road_env.ingest.rate)")
    parser.add_argument("--airborne-column", action="store_true",
                        help="add a column airborne (0/1) to the output: needs both "
                             "accelerometers and the linear-phase mode (with --resume the "
                             "saved choice applies)")
    parser.add_argument("--quiet", action="store_true", help="no summary on stderr")
    return parser


def write_rows(stream: TextIO, rows: np.ndarray) -> None:
    """``time,road`` lines, each number the shortest text that reads back exactly (repr;
    :func:`road_env.csv_format.rows_text`)."""
    if rows.shape[0]:
        stream.write(rows_text(rows))


#: Largest --block-rows: memory stays bounded (a block is held as text and numbers).
MAX_BLOCK_ROWS = 1 << 22


def _marked_text(rows: np.ndarray) -> str:
    """``time,road,airborne`` lines: the numbers as :func:`write_rows` writes them, the
    flag as 0 or 1."""
    lines = rows_text(rows[:, :2]).splitlines()
    flags = ("0", "1")
    return "".join(f"{line},{flags[int(flag)]}\n"
                   for line, flag in zip(lines, rows[:, 2].tolist(), strict=True))


class _Output(Output):
    """Where the rows go (:class:`road_env.cli_support.Output`): ``time,road`` lines
    (``time,road,airborne`` for rows of three columns)."""

    def write(self, rows: np.ndarray) -> None:
        if rows.shape[0]:
            self.write_text(_marked_text(rows) if rows.shape[1] == 3 else rows_text(rows))


def _check_paths(args: argparse.Namespace) -> None:
    """Refuse, before anything is opened, runs that would overwrite what they read."""
    reads = [("--gains", args.gains), ("--input", args.input)]
    refuse_overwrite([("--output", args.output), ("--save-state", args.save_state)], reads)
    # Saving where the state was read from is an atomic update: only the output may not.
    refuse_overwrite([("--output", args.output)], [("--resume", args.resume)])
    if args.save_state and not os.path.isdir(os.path.dirname(os.path.abspath(args.save_state))):
        raise UsageError(f"--save-state {args.save_state}: the directory does not exist")
    if args.input != "-" and args.output == "-":
        try:  # `--input X >> X` would read its own output forever
            if sys.stdout is not None and os.path.samestat(os.fstat(sys.stdout.fileno()),
                                                           os.stat(args.input)):
                raise UsageError(f"standard output is the --input file {args.input}: refused")
        except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
            pass


_say = say


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (documented in ``--help``)."""
    args = build_parser().parse_args(argv)
    output = None
    source = None
    try:
        if not 1 <= args.block_rows <= MAX_BLOCK_ROWS:
            raise UsageError(f"--block-rows must be within 1..{MAX_BLOCK_ROWS}, "
                             f"got {args.block_rows}")
        _check_paths(args)
        try:
            gain_file = read_gain_file(args.gains)
        except OSError as error:
            raise UsageError(f"--gains {args.gains}: cannot read: {error.strerror}") from None
        try:
            if args.resume:
                recoverer = StreamingRecoverer.from_state(gain_file, args.resume)
                if args.airborne_column and not recoverer.airborne_column:
                    raise UsageError(f"--airborne-column: the state {args.resume} was saved "
                                     "without it (the saved choice applies)")
            else:
                try:
                    recoverer = StreamingRecoverer(
                        gain_file, on_bad=args.on_bad, rate_tolerance=args.rate_tolerance,
                        max_accel=args.max_accel, max_gap_s=args.max_gap,
                        airborne_column=args.airborne_column)
                except ValueError as error:
                    if args.airborne_column and "airborne_column" in str(error):
                        raise UsageError(f"--airborne-column: --gains {args.gains}: "
                                         f"{error}") from None
                    raise
        except OSError as error:
            raise UsageError(f"--resume {args.resume}: cannot read: {error.strerror}") from None
        output = _Output(args.output)
        source = _open_input(args.input)
        stream, recoverer, _ = adapt_rate(  # --rate (road_env.ingest.stream_rate)
            parse_rate(args.rate), source, args.input, recoverer, bool(args.resume),
            bool(args.save_state), _say)
        status = _run(recoverer, stream, output, args)
        output.commit()
        return status
    except (UsageError, ValueError) as error:
        _error(str(error))
        return 2
    except BrokenPipeError:
        # The reader went away (| head): no message, and no complaint at exit either.
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, io.UnsupportedOperation):
            pass
        return 4
    except OSError as error:
        where = error.filename or ("standard input" if args.input == "-" else args.input)
        _error(f"{where}: {error.strerror or error}")
        return 4
    except KeyboardInterrupt:
        _error("interrupted")
        return 130
    finally:
        if output is not None:
            output.discard()
        if source is not None and source is not sys.stdin:
            try:
                if args.input == "-":
                    source.detach()  # the wrapper goes, sys.stdin stays open
                else:
                    source.close()
            except (OSError, ValueError):
                pass


def _read_header(source: TextIO, recoverer: StreamingRecoverer, name: str
                 ) -> tuple[list[str], list[int]]:
    wanted = ["time", *recoverer.columns] + (["speed"] if recoverer.policy is not None else [])
    header, index = read_header(source, name, wanted)
    return header, [index[column] for column in wanted]


def _run(recoverer: StreamingRecoverer, source: TextIO, output: _Output,
         args: argparse.Namespace) -> int:
    name = "standard input" if args.input == "-" else args.input
    header, columns = _read_header(source, recoverer, name)
    names = ["time", *recoverer.columns, "speed"]
    n_sensors = len(recoverer.columns)
    strict = recoverer.on_bad == "raise"
    output.open()
    if not args.resume:
        marked = getattr(recoverer, "airborne_column", False)
        output.write_header("time,road,airborne\n" if marked else "time,road\n")
    line_number = 2
    for lines in read_blocks(source, args.block_rows):
        values, numbers, problems = parse_block(lines, columns, len(header), line_number,
                                                strict, names)
        speed = values[:, 1 + n_sensors] if recoverer.policy is not None else None
        try:
            rows = recoverer.push(values[:, 1:1 + n_sensors], values[:, 0], speed)
        except BadSampleError as error:
            output.write(error.rows)
            line = int(numbers[error.position])
            detail = problems.get(line, error.reason)
            _error(f"{name}: line {line}: {detail}; {_stop(recoverer, output, args, line)}")
            return 3
        except FloatingPointError as error:
            _error(f"{name}: lines {line_number}-{line_number + len(lines) - 1}: {error}")
            return 3
        output.write(rows)
        line_number += len(lines)
    if args.save_state:
        recoverer.save_state(args.save_state)
    else:
        output.write(recoverer.finish())
    if not args.quiet:
        airborne = getattr(recoverer, "airborne_summary", lambda: None)()
        _say(f"road_env.runtime: {recoverer.n_samples} samples in, {recoverer.n_rows} rows "
             f"out, {recoverer.repair_summary()}, {recoverer.switches} gain switches, "
             f"latency {recoverer.latency_s:g} s" + ("" if airborne is None else
                                                     f"; {airborne}"))
    return 0


def _stop(recoverer: StreamingRecoverer, output: _Output, args: argparse.Namespace,
          line: int) -> str:
    """At a bad line: save the state or complete the held rows; say which."""
    if args.save_state:
        recoverer.save_state(args.save_state)
        return (f"stopped; {recoverer.n_rows} rows written, the state up to line {line - 1} "
                f"saved to {args.save_state}: fix line {line}, then --resume "
                f"{args.save_state} with the header and the lines from {line} on")
    held = recoverer.finish()
    output.write(held)
    if held.shape[0]:
        return (f"stopped; {recoverer.n_rows} rows written, the last {held.shape[0]} "
                "completed by holding the last value, as at the end of a stream "
                "(--save-state keeps them for a --resume instead)")
    return f"stopped; {recoverer.n_rows} rows written"
