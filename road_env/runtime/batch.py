"""Condition maps of many drives (``python -m road_env.runtime.batch``).

Every log the ``--inputs`` name (files, folders and zips of app exports, shell globs) goes
through the condition command's path (:func:`road_env.runtime.condition.condition_map`),
in parallel: in ``--jobs`` local processes, or on a Dask cluster (``--scheduler
tcp://host:8786``, or ``--scheduler local`` for a LocalCluster of ``--jobs`` workers; the
``dask`` extra). A worker holds one drive at a time, so memory is bounded per worker.

Resumable: each drive's result is written to ``--out``/drives/ as soon as it is done
(atomically, with the input's size and time and the gain file's fingerprint); a later run
skips the drives whose result matches and redoes the rest. A drive that fails is reported
(in the summary and on stderr) and never stops the others; it is tried again next time.

Outputs, written when every drive is done: ``summary.csv`` (one row per drive: status,
segments, length, length-weighted mean IRI, flagged segments, the percentage of samples
the runtime found airborne, the message of a failure),
``segments.csv`` (every segment of every drive, a ``drive`` column first) and
``segments.geojson`` (one FeatureCollection, a ``drive`` property on each feature). The
tables are sorted by input path, so any scheduler gives the same files.

Exit status (the contract of every command, :mod:`road_env.cli_support`, and its own 1):
0 every drive done; 1 some drives failed (each named with its file, line and column in the
summary; the others are written); 2 bad arguments or files (no inputs, a bad gain file, a
number outside its range, --out or one of its files an input however spelled); 4 I/O
error. The three tables are staged and moved into place together once all are written;
the per-drive records of ``drives/`` are written as each drive is done, so that an
interrupted batch resumes.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import hashlib
import json
import multiprocessing
import os
import sys
import warnings
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path

import numpy as np

from road_env.cli_support import (
    StagedFiles,
    UsageError,
    bounded_int,
    check_output_dir,
    dask_address,
    dask_executor,
    readable,
    refuse_overwrite,
    run_cli,
    say,
)
from road_env.condition import Segment
from road_env.gainfile import GainFile, atomic_write_text
from road_env.ingest.cli import add_prepare_arguments, log_reads
from road_env.runtime.condition import (
    SEGMENT_COLUMNS,
    add_condition_arguments,
    condition_map,
    geojson,
    read_gains,
    segments_csv,
)

__all__ = ["RESULT_FORMAT", "build_parser", "drive_result", "expand_inputs", "main",
           "run_batch"]

RESULT_FORMAT = "road-env-drive-condition"
#: The tables of --out, written together at the end.
BATCH_FILES = ("summary.csv", "segments.csv", "segments.geojson")
#: Most --jobs.
MAX_JOBS = 256
_SUMMARY_COLUMNS = ("drive", "status", "segments", "length_m", "mean_iri_m_per_km",
                    "low_speed_segments", "airborne_segments", "airborne_percent", "message")


def expand_inputs(patterns: list[str]) -> list[str]:
    """The logs ``patterns`` name (globs expanded, ``**`` recursive), sorted, distinct."""
    found: set[str] = set()
    for pattern in patterns:
        matches = glob.glob(pattern, recursive=True) if glob.has_magic(pattern) else [pattern]
        found.update(os.path.abspath(m) for m in matches)
    return sorted(found)


def _options(args: argparse.Namespace) -> dict:
    return {"format": args.format, "segment": args.segment, "spacing": args.spacing,
            "min_speed": args.min_speed, "gravity_cutoff": args.gravity_cutoff,
            "max_gap": args.max_gap, "rate": None, "gps": None, "speed": args.speed}


def drive_result(path: str, gains: dict, options: dict) -> dict:
    """One drive's condition, as plain data (runs in a worker; writes nothing).

    ``{"drive", "status": "ok" | "error", "message", "summary", "segments",
    "airborne_share"}`` (the share of samples the runtime found airborne, or None).
    """
    try:
        from threadpoolctl import threadpool_limits
        limits = threadpool_limits(limits=1)  # the recoverer's small products: one thread
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        limits = contextlib.nullcontext()
    with limits, warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # (the contract: no warning on the terminal)
        try:
            gain_file = GainFile.from_dict(gains)
            result = condition_map(argparse.Namespace(input=path, **options), gain_file)
        except (ValueError, OSError, UsageError) as error:  # (LogError, DataError too)
            return _failed(path, str(error))
        except MemoryError:
            return _failed(path, "out of memory: the drive needs more than this worker has")
        except Exception as error:  # a bug: this drive fails, the others go on
            return _failed(path, f"unexpected {type(error).__name__}: {error} (a bug: "
                           "please report it)")
    return {"drive": path, "status": "ok", "message": "", "summary": result.summary,
            "segments": [asdict(s) for s in result.segments],
            "airborne_share": result.airborne_share}


def _failed(path: str, message: str) -> dict:
    """A drive's failure, as :func:`drive_result` returns it (one line)."""
    return {"drive": path, "status": "error", "message": readable(message),
            "summary": [], "segments": []}


def _key(path: str) -> str:
    digest = hashlib.sha256(path.encode()).hexdigest()[:12]
    stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in Path(path).name)
    return f"{stem}-{digest}.json"


def _stamp(path: str) -> dict:
    """What identifies an input's content cheaply: size and modification time."""
    info = os.stat(path)
    return {"size": info.st_size, "mtime_ns": info.st_mtime_ns}


def _done(record_path: Path, path: str, fingerprint: str, options: dict) -> dict | None:
    """The stored result of a drive, if it is for this input, gain file and options."""
    try:
        record = json.loads(record_path.read_text())
    except (OSError, ValueError):
        return None
    try:
        same = (record.get("format") == RESULT_FORMAT and record.get("drive") == path
                and record.get("input") == _stamp(path)
                and record.get("gains") == fingerprint and record.get("options") == options)
    except OSError:
        return None
    if not (same and record.get("status") == "ok"):
        return None
    try:  # a record edited or damaged by hand is redone, not trusted
        _summary_row(record)
        json.dumps(record, allow_nan=False)
    except (TypeError, ValueError, KeyError, AttributeError):
        return None
    return record


@contextlib.contextmanager
def open_executor(jobs: int, scheduler: str | None) -> Iterator[Executor | None]:
    """None (this process), local processes, or a Dask cluster's executor."""
    if scheduler:
        with dask_executor(scheduler, local_workers=jobs) as executor:
            yield executor
    elif jobs > 1:
        # spawn: no fork of a process that runs threads (BLAS pools).
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            yield pool
    else:
        yield None


def run_batch(inputs: list[str], gain_file: GainFile, options: dict, out: Path,
              executor: Executor | None, report=say) -> list[dict]:
    """Every drive's result (stored ones reused), sorted by input; each new one written
    to ``out/drives`` as it completes."""
    drives_dir = out / "drives"
    drives_dir.mkdir(parents=True, exist_ok=True)
    fingerprint = gain_file.fingerprint()
    gains = gain_file.to_dict()
    results: dict[str, dict] = {}
    todo = []
    for path in inputs:
        record = _done(drives_dir / _key(path), path, fingerprint, options)
        if record is not None:
            results[path] = record
        else:
            todo.append(path)
    if len(results):
        report(f"{len(results)} of {len(inputs)} drives done before: skipped")

    def store(result: dict) -> None:
        path = result["drive"]
        results[path] = result
        if result["status"] == "ok":
            record = {"format": RESULT_FORMAT, "gains": fingerprint, "options": options,
                      "input": _stamp(path), **result}
            atomic_write_text(drives_dir / _key(path), json.dumps(record) + "\n")
        else:
            report(f"failed: {result['message']}")

    if executor is None:
        for path in todo:
            store(drive_result(path, gains, options))
    else:
        futures = {executor.submit(drive_result, path, gains, options): path
                   for path in todo}
        for future in as_completed(futures):
            try:
                result = future.result()
            except Exception as error:  # the worker died (a crash, memory): this drive
                result = _failed(futures[future], f"the worker failed: "
                                 f"{type(error).__name__}: {error}")
            store(result)
    return [results[path] for path in inputs]


def _segments_of(result: dict) -> list[Segment]:
    return [Segment(**{**s, "path": tuple(tuple(p) for p in s["path"])})
            for s in result["segments"]]


def _summary_row(result: dict) -> dict:
    table = _segments_of(result)
    length = sum(s.end_m - s.start_m for s in table)
    mean = (sum(s.iri * (s.end_m - s.start_m) for s in table) / length) if length else None
    return {"drive": result["drive"], "status": result["status"], "segments": len(table),
            "length_m": round(length, 3), "mean_iri_m_per_km":
            None if mean is None else round(mean, 6),
            "low_speed_segments": sum(s.low_speed for s in table),
            "airborne_segments": sum(bool(s.airborne) for s in table),
            "airborne_percent": _percent(result.get("airborne_share")),
            "message": result["message"]}


def _percent(share: float | None) -> float | None:
    """A share as a percentage to 1e-4, or None (no lift-off test, or a record stored
    before the runtime had one)."""
    if share is None:
        return None
    if not (isinstance(share, (int, float)) and 0 <= share <= 1):
        raise ValueError(f"airborne_share: must be within 0 and 1, got {share!r}")
    return round(100 * float(share), 4)


def _csv_field(value: object) -> str:
    text = "" if value is None else str(value)
    if any(c in text for c in ',"\n'):
        text = '"' + text.replace('"', '""') + '"'
    return text


def write_outputs(results: list[dict], out: Path) -> list[str]:
    """summary.csv, segments.csv and segments.geojson of all drives (:data:`BATCH_FILES`),
    staged and moved into place together."""
    with StagedFiles() as staged:
        _write_tables(results, out, staged)
        staged.commit()
    return list(BATCH_FILES)


def _write_tables(results: list[dict], out: Path, staged: StagedFiles) -> None:
    def write(name: str, text: str) -> None:
        staged.path(out / name).write_text(text, encoding="utf-8")

    rows = [_summary_row(r) for r in results]
    write("summary.csv", "\n".join(
        [",".join(_SUMMARY_COLUMNS)] + [",".join(_csv_field(row[c]) for c in _SUMMARY_COLUMNS)
                                        for row in rows]) + "\n")
    lines = ["drive," + ",".join(SEGMENT_COLUMNS)]
    features = []
    for result in results:
        table = _segments_of(result)
        if not table:
            continue
        body = segments_csv(table).splitlines()[1:]
        lines += [f"{_csv_field(result['drive'])},{line}" for line in body]
        if table[0].path:
            for feature in geojson(table, result["drive"])["features"]:
                feature["properties"]["drive"] = result["drive"]
                features.append(feature)
    write("segments.csv", "\n".join(lines) + "\n")
    write("segments.geojson", json.dumps({"type": "FeatureCollection", "features": features},
                                         allow_nan=False) + "\n")


def _scheduler(text: str) -> str:
    """``local`` or a Dask scheduler's address."""
    return "local" if text.strip() == "local" else dask_address(text)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m road_env.runtime.batch", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    parser.add_argument("--gains", required=True, metavar="FILE", help="gain file (JSON)")
    parser.add_argument("--inputs", required=True, nargs="+", metavar="PATH|GLOB",
                        help="logs: files, folders or zips, or globs ('drives/*.zip', "
                             "'fleet/**/*.csv')")
    add_prepare_arguments(parser)
    add_condition_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, metavar="DIR")
    parallel = parser.add_argument_group("parallelism")
    parallel.add_argument("--jobs", type=bounded_int(1, MAX_JOBS), default=1, metavar="N",
                          help="local worker processes (default 1: in this process); with "
                               "--scheduler local, the LocalCluster's workers")
    parallel.add_argument("--scheduler", type=_scheduler, default=None,
                          metavar="ADDRESS|local",
                          help="run the drives on a Dask cluster (tcp://host:8786), or on a "
                               "LocalCluster started here ('local')")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    return run_cli(build_parser(), argv, _main)


def _check(args: argparse.Namespace) -> list[str]:
    """The inputs the arguments name, and every file checked before any drive runs."""
    inputs = expand_inputs(args.inputs)
    missing = [p for p in inputs if not os.path.exists(p)]
    if missing:
        raise UsageError(f"--inputs: {missing[0]}: no such file or directory")
    if not inputs:
        raise UsageError(f"--inputs {' '.join(args.inputs)}: no file matches")
    out = check_output_dir("--out", args.out)
    refuse_overwrite([("--out", args.out), ("--out", out / "drives"),
                      *[("--out", out / name) for name in BATCH_FILES]],
                     [("--gains", args.gains),
                      *[read for path in inputs for read in log_reads("--inputs", path)]])
    return inputs


def _main(args: argparse.Namespace) -> int:
    report = (lambda text: None) if args.quiet else (
        lambda text: say(f"road_env.runtime.batch: {text}"))
    inputs = _check(args)
    gain_file = read_gains(args.gains)
    with open_executor(args.jobs, args.scheduler) as executor:
        results = run_batch(inputs, gain_file, _options(args), args.out, executor, report)
    written = write_outputs(results, args.out)
    failed = sum(r["status"] != "ok" for r in results)
    report(f"{len(results) - failed} of {len(results)} drives done, {failed} failed; wrote "
           f"{', '.join(written)} to {args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
