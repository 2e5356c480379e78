"""Command line of the calibration: ``python -m road_env.calibrate``.

Reads a start gain file and one or more drives in the runtime's CSV format, calibrates the
car (:func:`road_env.calibration.calibrate`) and writes the calibrated gain file, which
``python -m road_env.runtime --gains CAL.json`` runs unchanged.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import multiprocessing
import os
import re
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from road_env.calibration import CalibrationError, Drive, calibrate
from road_env.calibration.fleet import SpectralAccumulator, calibrate_fleet
from road_env.calibration.quality import fit_problems
from road_env.cli_support import (
    MAX_INPUT_BYTES,
    MAX_LINE_CHARS,
    MAX_SPEED,
    MAX_SPEED_STEP,
    Columns,
    DataError,
    StagedFiles,
    UsageError,
    bounded_float,
    bounded_int,
    check_input_size,
    check_output_file,
    check_speed,
    open_text,
    parse_block,
    read_blocks,
    read_csv,
    read_header,
    refuse_overwrite,
    run_cli,
    same_file,
    say,
)
from road_env.gainfile import read_gain_file, write_gain_file
from road_env.progress import Progress

DESCRIPTION = """\
Calibrate a gain file's car from the vehicle's own drives, and write a gain file whose car
is the calibrated one (provenance: how, from which data, with what uncertainty).

blind (default): accelerations and speed alone, under the ISO 8608 road prior (the
  recovered road's spectrum is a power law); needs both accelerometers and the speed.
reference (--profile): surveyed profiles identify the car (tyre-force: least squares on
  the tyre force; observer: output error, the car driven over the profile and fitted to
  the measured accelerations, sprung sensor alone or both, then the observer's gains
  re-tuned for the identified car by Nelder-Mead, --retune-budget evaluations). From the
  sprung sensor alone, where the identified damper rebound/compression ratio is
  significant, the switched fixed-lag smoother that carries it is tuned too
  (--switched-budget evaluations) and the file is whichever of the two recovers the
  surveyed drives better through the runtime (a kalman file when the smoother wins; the
  provenance gives both errors).

input CSV: the runtime's format, header line then one sample per line: time (s, at the
  start gain file's sample rate), sprung_accel and unsprung_accel (m/s^2, each within
  +-1000 and not constant), and speed (m/s, every sample within 0..400, no jump over
  10 m/s between samples, within 30 % of its mean: one drive at one speed) as a column or
  --speed. Several --input files calibrate jointly; an --input with * ? or [ that names
  no file is a pattern (quoted, so the shell leaves it), its matches taken in order.

many drives (--fleet): every --input is read in blocks and streamed through spectra per
  speed bin (road_env.calibration.fleet: memory bounded whatever the hours; the speed may
  vary within a drive, windows whose speed varies by over 5 %, with the tyre off the road
  or with a road event are left out and counted); blind only (no --profile, no --plot);
  from speed bins 1.3x apart, the speed criterion, else the power-law prior and its
  refusal. --jobs N reads N files at once in worker processes. Progress per file on
  stderr.
profile CSV: header time,road (s, m), the input's time base, every sample of it; one
  --profile per --input.

the fit is checked before anything is written: reference, the runtime's recovered road
  against the profile with the calibrated and the start car; blind, the spectrum check.
  A calibration worse than its start or a poor fit is refused (status 3) unless --force,
  which writes it with the problem in its provenance.

outputs: --output (and --plot) are written when everything has succeeded, each atomically;
  neither may be an input (however the path is spelled) or the other.

Progress and a summary (each parameter with its uncertainty, the fit check) go to stderr.

exit status: 0 done; 2 bad arguments, files, gain file or CSV header (a missing or repeated
  column); 3 bad data, naming the file, the line and the column (bad or irregular samples,
  another sample rate, a dead accelerometer, a speed out of bounds, data that cannot support
  a calibration: too short, too smooth, one sensor where two are needed, no speed; a blind
  fit whose road is not the power law its prior assumes, too little excitation near the
  modes; a reference fit that does not identify a ratio: the message says why and what
  would help), or a fit refused by the check; --force writes the file anyway, marked
  UNRELIABLE in its provenance; 4 I/O error.
"""

#: Largest --jobs (worker processes reading drive files at once).
MAX_JOBS = 64
#: Largest --budget: each evaluation simulates every drive (about 10 ms for a 12 s drive),
#: so this is hours already.
MAX_BUDGET = 100_000
#: Most evaluations of the switched smoother's tuning (each some 0.1 s: at most minutes).
MAX_SWITCHED_BUDGET = 1000
#: The fastest an evaluation of the observer's reference calibration goes, per sample
#: (measured: 7 us on one core of the 2-core test machine), and the longest run accepted.
SECONDS_PER_SAMPLE_EVALUATION = 1e-6
MAX_HOURS = 24.0
#: Physical bound on |acceleration|, m/s^2 (the runtime's default --max-accel).
MAX_ACCEL = 1000.0
#: A drive's speed may vary this much (relative) about its mean: the blind calibration
#: states the road prior in space with one speed per drive.
MAX_SPEED_SPREAD = 0.3


#: An inf or a nan in a line for people: a result that could not be computed.
_NON_FINITE = re.compile(r"(?<![\w.])[-+]?(inf|nan)(?!\w)", re.IGNORECASE)


class BadData(DataError):
    """Data the calibration refuses (exit status 3)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m road_env.calibrate",
                                     description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--gains", required=True, metavar="START.json",
                        help="start gain file: sample rate, high-pass, gains, start car")
    parser.add_argument("--input", required=True, action="append", metavar="CSV",
                        help="drive CSV (repeat for several drives)")
    parser.add_argument("--output", required=True, metavar="CAL.json",
                        help="calibrated gain file to write (atomically)")
    parser.add_argument("--profile", action="append", metavar="CSV",
                        help="surveyed profile of each --input, in order: a reference "
                             "calibration")
    parser.add_argument("--method", choices=("tyre-force", "observer"),
                        help="structure of the output (default: the start file's)")
    parser.add_argument("--speed", type=bounded_float(0.0, MAX_SPEED, low_open=True,
                                                      unit="m/s"), metavar="V",
                        help="speed in m/s for inputs without a speed column")
    parser.add_argument("--noise", type=bounded_float(0.0, 100.0,
                                                      unit="m/s^2"), metavar="STD",
                        help="accelerometer noise in m/s^2 (default: estimated)")
    parser.add_argument("--optimiser", default="cmaes",
                        help="unused since the observer's reference calibration became "
                             "output-error identification (kept for old command lines)")
    parser.add_argument("--budget", type=bounded_int(1, MAX_BUDGET), default=300,
                        help=f"unused likewise (see --retune-budget; at most {MAX_BUDGET:,})")
    parser.add_argument("--retune-budget", type=bounded_int(0, MAX_BUDGET), default=150,
                        metavar="N",
                        help="evaluations of the observer's gain re-tuning after a reference "
                             "calibration (default 150; 0 keeps the start file's gains)")
    parser.add_argument("--switched-budget", type=bounded_int(0, MAX_SWITCHED_BUDGET),
                        default=40, metavar="N",
                        help="evaluations of the switched smoother's tuning after a sprung-only "
                             "reference calibration that finds the damper asymmetric (default "
                             f"40, at most {MAX_SWITCHED_BUDGET}; 0 keeps the observer)")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="draw the recovered road's spectrum before and after")
    parser.add_argument("--force", action="store_true",
                        help="write the file even where the data cannot support the "
                             "calibration or the fit check refuses it (worse than its start, "
                             "or a poor fit): exit 3 otherwise; marked UNRELIABLE in its "
                             "provenance")
    parser.add_argument("--fleet", action="store_true",
                        help="many drives: stream every --input through spectra per speed "
                             "bin (bounded memory, the speed may vary within a drive)")
    parser.add_argument("--jobs", type=bounded_int(1, MAX_JOBS), default=1, metavar="N",
                        help="with --fleet: read N files at once, each in a worker process, "
                             "and add their spectra (default 1)")
    parser.add_argument("--quiet", action="store_true", help="no progress or summary")
    return parser


def _load(path: str, columns: list[str], fs: float, flag: str,
          optional: tuple[str, ...] = ()) -> Columns:
    """Columns of a CSV by name (:func:`road_env.cli_support.read_csv`), its time base
    checked against ``fs``."""
    data = read_csv(path, columns, optional, flag=flag)
    if data.n_rows < 2:
        raise BadData(f"{path}: fewer than 2 samples")
    steps = np.diff(data["time"])
    bad = np.flatnonzero(~(np.abs(steps * fs - 1.0) <= 0.01))
    if bad.size:
        k = int(bad[0])
        raise BadData(f"{data.where(k + 1, 'time')}: time step {steps[k]:.6g} s; the start "
                      f"gain file runs at {fs:g} Hz (step {1 / fs:.6g} s)")
    return data


def _check_channel(data: Columns, column: str) -> None:
    """An accelerometer channel: within the physical bound, and not constant."""
    values = data[column]
    beyond = np.flatnonzero(np.abs(values) > MAX_ACCEL)
    if beyond.size:
        k = int(beyond[0])
        raise BadData(f"{data.where(k, column)} is {values[k]:g} m/s^2, beyond the physical "
                      f"bound of +-{MAX_ACCEL:g}")
    if np.ptp(values) == 0:
        raise BadData(f"{data.name}: {column}: every sample is {values[0]:g} m/s^2: a dead or "
                      "disconnected accelerometer (leave the column out if it is not there)")


def _mean_speed(data: Columns) -> float:
    """The drive's speed from its column, checked sample by sample."""
    speed = check_speed(data)
    mean = float(np.mean(speed))
    far = np.flatnonzero(np.abs(speed - mean) > MAX_SPEED_SPREAD * mean)
    if far.size:
        k = int(far[0])
        raise BadData(f"{data.where(k, 'speed')} is {speed[k]:g} m/s, more than "
                      f"{100 * MAX_SPEED_SPREAD:g} % from the drive's mean {mean:.4g} m/s: the "
                      "calibration takes one speed per drive; split the drive")
    return mean


def _drives(args: argparse.Namespace, start) -> list[Drive]:
    fs = start.sample_rate_hz
    profiles = args.profile or []
    drives = []
    for k, path in enumerate(args.input):
        data = _load(path, ["time"], fs, "--input",
                     optional=("sprung_accel", "unsprung_accel", "speed"))
        channels = [name for name in ("sprung_accel", "unsprung_accel") if name in data]
        if not channels:
            raise UsageError(f"{path}: line 1: the header has no sprung_accel or "
                             "unsprung_accel column")
        for name in channels:
            _check_channel(data, name)
        sensors = "both" if len(channels) == 2 else channels[0].removesuffix("_accel")
        speed = _mean_speed(data) if "speed" in data else args.speed
        road = None
        if profiles:
            profile = _load(profiles[k], ["time", "road"], fs, "--profile")
            if profile.n_rows != data.n_rows or not np.allclose(
                    profile["time"], data["time"], atol=0.01 / fs, rtol=0.0):
                raise BadData(f"{profiles[k]}: not on the time base of {path} "
                              f"({profile.n_rows} and {data.n_rows} samples, from "
                              f"{profile['time'][0]:g} and {data['time'][0]:g} s): a profile "
                              "covers its drive sample by sample")
            if np.ptp(profile["road"]) == 0:
                raise BadData(f"{profiles[k]}: road: every sample is "
                              f"{profile['road'][0]:g} m: a flat profile identifies no car")
            road = profile["road"]
        drives.append(Drive(np.stack([data[name] for name in channels]), fs, sensors, speed,
                            road, name=Path(path).name))
    return drives


def _plot(path: str, calibration, drives: list[Drive], start) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from road_env.calibration.blind import recovered_spectrum

    def ratios(gain_file) -> tuple[float, float]:
        if gain_file.method == "tyre-force":
            return gain_file.tyre_force.ratios
        return gain_file.car.ms / gain_file.car.kt, gain_file.car.mu / gain_file.car.kt

    before, after = ratios(start), ratios(calibration.gain_file)
    usable = [d for d in drives if d.sensors == "both" and d.speed is not None]
    fig, axes = plt.subplots(1, max(len(usable), 1), figsize=(6.4 * max(len(usable), 1), 4.4),
                             squeeze=False)
    for ax, drive in zip(axes[0], usable, strict=False):
        freqs, (psd0, psd1) = recovered_spectrum(drive, [before, after])
        ax.loglog(freqs, psd0 * freqs ** 2, color="tab:red", lw=1.2,
                  label=f"start car: a={before[0]:.4g}, b={before[1]:.3g} s$^2$")
        ax.loglog(freqs, psd1 * freqs ** 2, color="tab:blue", lw=1.5,
                  label=f"calibrated: a={after[0]:.4g}, b={after[1]:.3g} s$^2$")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("PSD x f$^2$ (m$^2$ Hz)  [flat = ISO 8608, w = 2]")
        ax.set_title(f"{drive.name}: recovered road (tyre force), {drive.speed:.3g} m/s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{calibration.kind} {calibration.method} calibration: the recovered road's "
                 f"spectrum before and after", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _check_arguments(args: argparse.Namespace) -> None:
    """Everything about the arguments and files, before anything is read or computed."""
    profiles = args.profile or []
    if profiles and len(profiles) != len(args.input):
        raise UsageError(f"--profile: {len(profiles)} profile(s) for {len(args.input)} "
                         f"input(s); give one per input, in order")
    reads = [("--gains", args.gains), *[("--input", p) for p in args.input],
             *[("--profile", p) for p in profiles]]
    for k, (flag, path) in enumerate(reads[1:], start=1):
        for other_flag, other in reads[k + 1:]:
            if same_file(path, other):
                raise UsageError(f"{flag} {path} and {other_flag} {other} are the same file: "
                                 "a drive counts once")
    refuse_overwrite([("--output", args.output), ("--plot", args.plot)], reads)
    total = sum(check_input_size(path, flag) for flag, path in reads[1:])
    if total > MAX_INPUT_BYTES:
        raise UsageError(f"the inputs hold {total:,} bytes together, more than the "
                         f"{MAX_INPUT_BYTES:,} this command reads into memory")
    check_output_file("--output", args.output)
    if args.plot:
        check_output_file("--plot", args.plot)
        try:
            from matplotlib.backend_bases import FigureCanvasBase
        except ImportError:
            raise UsageError("--plot needs matplotlib: python -m pip install matplotlib") \
                from None
        kinds = FigureCanvasBase.get_supported_filetypes()
        kind = Path(args.plot).suffix[1:].lower() or "png"
        if kind not in kinds:
            raise UsageError(f"--plot {args.plot}: matplotlib cannot write {kind!r} files; "
                             f"use one of {', '.join(sorted(kinds))}")


def _check_search(args: argparse.Namespace, start, drives: list[Drive]) -> None:
    """The observer's reference calibration: a registered --optimiser, and a --budget that
    takes at most :data:`MAX_HOURS` at the fastest (it simulates every drive once per
    evaluation)."""
    if not args.profile or (args.method or start.method) != "observer":
        return
    try:
        from optimizers.registry import registry
    except ImportError:  # (the calibration says so itself)
        registry = None
    if registry is not None:
        searches = [name for name in registry.names() if not registry.get(name).trains_policy]
        if args.optimiser not in searches:
            known = "trains a policy on drives, not" if args.optimiser in registry else \
                "is not"
            raise UsageError(f"--optimiser {args.optimiser!r} {known} a search of the car's "
                             f"ratios; choose from {', '.join(searches)}")
    samples = sum(drive.accelerations.shape[1] for drive in drives)
    hours = args.budget * samples * SECONDS_PER_SAMPLE_EVALUATION / 3600.0
    if hours > MAX_HOURS:
        raise UsageError(f"--budget {args.budget}: {args.budget:,} evaluations of {samples:,} "
                         f"samples take {hours:.3g} h at the least, more than {MAX_HOURS:g} h; "
                         "give a smaller budget or shorter drives")


def _read_start(path: str):
    try:
        return read_gain_file(path)
    except OSError as exc:
        raise UsageError(f"--gains {path}: cannot read: {exc.strerror}") from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _checked(result, start, drives: list[Drive], force: bool):
    """The calibration, its fit checked (:func:`road_env.calibration.quality.fit_problems`):
    refused (exit 3) when it fails, unless ``force``, which marks the provenance."""
    quality = fit_problems(result, start, drives)
    unknown = [line.strip() for line in result.summary() if _NON_FINITE.search(line)]
    if unknown:
        quality = replace(quality, problems=(*quality.problems, "not every number of the "
                                             f"summary is finite: {'; '.join(unknown)}"))
    if quality.problems:
        problems = "; ".join(quality.problems)
        if not force:
            raise BadData(f"the calibration is refused: {problems}; nothing written (--force "
                          "writes it anyway, marked in its provenance)")
        provenance = result.gain_file.provenance
        notes = f"{provenance.notes}; WRITTEN WITH --force DESPITE THE FIT CHECK: {problems}"
        gain_file = replace(result.gain_file, provenance=replace(provenance, notes=notes))
        result = replace(result, gain_file=gain_file, notes=notes)
    return replace(result, extra={**result.extra, "fit check": quality.line()
                                  + ("; FORCED" if quality.problems else "")}), quality


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (documented in ``--help``)."""
    return run_cli(build_parser(), argv, _main)


def _expand_inputs(args: argparse.Namespace) -> None:
    """Each --input that is no file but holds ``*``, ``?`` or ``[``: its matches, sorted;
    a pattern matching nothing is refused (exit 2)."""
    paths = []
    for path in args.input:
        if not os.path.lexists(path) and glob.has_magic(path):
            found = sorted(p for p in glob.glob(path) if os.path.isfile(p))
            if not found:
                raise UsageError(f"--input {path}: the pattern matches no file")
            paths += found
        else:
            paths.append(path)
    args.input = paths


def _main(args: argparse.Namespace) -> int:
    _expand_inputs(args)
    if args.fleet:
        return _fleet_main(args)
    _check_arguments(args)
    # Errors are reported after the progress lines, as the last line on stderr.
    with Progress(3.0, label="calibrate", quiet=args.quiet) as progress, StagedFiles() as staged:
        with progress.stage("read the start file and the drives", cost=0.5) as stage:
            start = _read_start(args.gains)
            drives = _drives(args, start)
            stage.done(f"read {len(drives)} drive(s), "
                       f"{sum(d.duration for d in drives):.4g} s")
        _check_search(args, start, drives)
        with progress.stage("calibrate", cost=2.0) as stage:
            try:
                result = calibrate(start, drives, method=args.method,
                                   optimiser=args.optimiser, budget=args.budget,
                                   noise_std=args.noise, retune_budget=args.retune_budget,
                                   switched_budget=args.switched_budget, force=args.force)
            except CalibrationError as exc:
                raise BadData(str(exc)) from None
            except ValueError as exc:  # (numpy's LinAlgError among them)
                hint = ("is each profile that of its drive?" if args.profile else
                        "are the two accelerometers distinct channels of one drive?")
                raise BadData(f"the data cannot support a calibration ({exc}): "
                              f"{hint}") from None
            result, quality = _checked(result, start, drives, args.force)
            stage.done(f"{result.kind} {result.method} calibration done")
        with progress.stage("write", cost=0.5) as stage:
            write_gain_file(staged.path(args.output), result.gain_file)
            if args.plot:
                try:
                    _plot(staged.path(args.plot), result, drives, start)
                except (ValueError, RuntimeError) as exc:  # (a format matplotlib lacks)
                    raise UsageError(f"--plot {args.plot}: {exc}") from None
            staged.commit()
            stage.done(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    if not args.quiet:
        for line in result.summary():
            say(line)
        if quality.problems:
            say(f"warning: written with --force: {'; '.join(quality.problems)}")
    return 0


# -- many drives -----------------------------------------------------------------------------
#: Rows read and parsed at a time (the runtime's CSV path reads in such blocks).
FLEET_BLOCK_ROWS = 65536


class _Quiet:
    """A progress stage that says nothing (a worker process's)."""

    def status(self, message: str) -> None:
        pass


def _accumulate_file(path: str, fs: float, start: tuple[float, float], mu_per_ms: float,
                     noise: float | None, speed: float | None
                     ) -> tuple[SpectralAccumulator, int]:
    """One drive file's own accumulator (a worker's job under --jobs) and its rows."""
    accumulator = SpectralAccumulator(fs, start, mu_per_ms, noise_std=noise)
    return accumulator, _stream_drive(path, accumulator, speed, _Quiet())


def _check_fleet_arguments(args: argparse.Namespace) -> list[int]:
    """The arguments of --fleet, before anything is read: no --profile, no --plot, no input
    twice or an output; the inputs' sizes (for the progress)."""
    if args.profile:
        raise UsageError("--profile: a reference calibration reads whole drives; --fleet is "
                         "blind (leave out --fleet, or --profile)")
    if args.plot:
        raise UsageError("--plot: not available with --fleet (the spectra are per speed "
                         "bin, not per drive)")
    reads = [("--gains", args.gains), *[("--input", p) for p in args.input]]
    sizes = []
    for k, (flag, path) in enumerate(reads[1:], start=1):
        try:
            sizes.append(os.stat(path).st_size if path != "-" else 0)
        except OSError as exc:
            raise UsageError(f"{flag} {path}: cannot open: {exc.strerror}") from None
        for other_flag, other in reads[k + 1:]:
            if same_file(path, other):
                raise UsageError(f"{flag} {path} and {other_flag} {other} are the same file: "
                                 "a drive counts once")
    refuse_overwrite([("--output", args.output)], reads)
    check_output_file("--output", args.output)
    return sizes


def _stream_drive(path: str, accumulator: SpectralAccumulator, default_speed: float | None,
                  stage) -> int:
    """One drive CSV read in blocks into ``accumulator``, checked as it goes (the time step
    at the accumulator's rate, the accelerometers' bound, the speed sample by sample);
    the rows read."""
    fs = accumulator.fs
    name = path
    source = open_text(path, "--input")
    try:
        header, index = read_header(source, name, ["time", "sprung_accel", "unsprung_accel"],
                                    ["speed"])
        names = list(index)
        columns = [index[c] for c in names]
        if "speed" not in index and default_speed is None:
            raise BadData(f"{name}: no speed: the blind calibration needs the speed (give a "
                          "speed column or --speed)")
        line = 2
        rows = 0
        last_time = last_speed = None
        low = np.full(2, np.inf)
        high = np.full(2, -np.inf)
        for lines in read_blocks(source, FLEET_BLOCK_ROWS, MAX_LINE_CHARS, name):
            values, numbers, problems = parse_block(lines, columns, len(header), line, True,
                                                    names)
            line += len(lines)
            if problems:
                first = min(problems)
                raise BadData(f"{name}: line {first}: {problems[first]}")
            if not values.shape[0]:
                continue
            bad = ~np.isfinite(values)
            if bad.any():
                row, column = np.argwhere(bad)[0]
                raise BadData(f"{name}: line {int(numbers[row])}: {names[column]} is "
                              f"{float(values[row, column])!r}: not a finite number")
            time = values[:, 0]
            steps = np.diff(time if last_time is None else np.r_[last_time, time])
            off = np.flatnonzero(~(np.abs(steps * fs - 1.0) <= 0.01))
            if off.size:
                k = int(off[0]) + (1 if last_time is None else 0)
                raise BadData(f"{name}: line {int(numbers[k])}: time: time step "
                              f"{steps[off[0]]:.6g} s; the start gain file runs at {fs:g} Hz "
                              f"(step {1 / fs:.6g} s)")
            accel = values[:, 1:3].T
            beyond = np.argwhere(np.abs(accel) > MAX_ACCEL)
            if beyond.size:
                channel, row = beyond[0]
                raise BadData(f"{name}: line {int(numbers[row])}: {names[1 + channel]} is "
                              f"{accel[channel, row]:g} m/s^2, beyond the physical bound of "
                              f"+-{MAX_ACCEL:g}")
            low = np.minimum(low, accel.min(axis=1))
            high = np.maximum(high, accel.max(axis=1))
            if "speed" in index:
                speed = values[:, names.index("speed")]
                out = np.flatnonzero(~((speed > 0) & (speed <= MAX_SPEED)))
                if out.size:
                    k = int(out[0])
                    raise BadData(f"{name}: line {int(numbers[k])}: speed is "
                                  f"{float(speed[k])!r} m/s, outside 0..{MAX_SPEED:g} (the "
                                  "vehicle must be moving)")
                jumps = np.abs(np.diff(speed if last_speed is None else np.r_[last_speed,
                                                                               speed]))
                far = np.flatnonzero(jumps > MAX_SPEED_STEP)
                if far.size:
                    k = int(far[0]) + (1 if last_speed is None else 0)
                    before = speed[k - 1] if k > 0 else last_speed
                    raise BadData(f"{name}: line {int(numbers[k])}: speed jumps from "
                                  f"{float(before):g} to {float(speed[k]):g} m/s in one "
                                  f"sample (more than {MAX_SPEED_STEP:g} m/s): a glitch")
                last_speed = float(speed[-1])
            else:
                speed = float(default_speed)
            last_time = float(time[-1])
            accumulator.push(accel, speed, name=Path(path).name)
            rows += values.shape[0]
            stage.status(f"{Path(path).name}: {rows / fs / 60:.1f} min read")
        if rows == 0:
            raise BadData(f"{name}: no data lines after the header")
        dead = np.flatnonzero(high - low == 0)
        if dead.size:
            column = names[1 + int(dead[0])]
            raise BadData(f"{name}: {column}: every sample is {low[dead[0]]:g} m/s^2: a dead or "
                          "disconnected accelerometer")
    except UnicodeDecodeError as exc:
        raise BadData(f"{name}: bytes that are not UTF-8 ({exc.reason})") from None
    finally:
        if source is not sys.stdin:
            source.close()
    accumulator.end_drive()
    return rows


def _fleet_main(args: argparse.Namespace) -> int:
    sizes = _check_fleet_arguments(args)
    total = max(float(sum(sizes)), 1.0)
    with Progress(total * 1.1, label="calibrate --fleet", quiet=args.quiet) as progress, \
            StagedFiles() as staged:
        start = _read_start(args.gains)
        car = start.car
        setup = (start.sample_rate_hz, (car.ms / car.kt, car.mu / car.kt), car.mu / car.ms,
                 args.noise)
        accumulator = SpectralAccumulator(*setup[:3], noise_std=args.noise)
        jobs = min(args.jobs, len(args.input))
        if jobs > 1 and "-" in args.input:
            raise UsageError("--jobs: standard input (--input -) is read in this process; "
                             "give --jobs 1")
        with contextlib.ExitStack() as stack:
            pool = None
            if jobs > 1:  # each file into its own accumulator, added in the inputs' order
                pool = stack.enter_context(ProcessPoolExecutor(
                    jobs, mp_context=multiprocessing.get_context("spawn")))
                futures = [pool.submit(_accumulate_file, path, *setup, args.speed)
                           for path in args.input]
            for k, (path, size) in enumerate(zip(args.input, sizes, strict=True)):
                with progress.stage(f"read {path}", cost=max(float(size), 1.0)) as stage:
                    if pool is None:
                        rows = _stream_drive(path, accumulator, args.speed, stage)
                    else:
                        try:
                            part, rows = futures[k].result()
                        except BaseException:
                            pool.shutdown(wait=False, cancel_futures=True)
                            raise
                        accumulator.merge(part)
                    stage.done(f"{path}: {rows / start.sample_rate_hz / 60:.3g} min; "
                               f"{accumulator.counts['kept']} windows kept so far")
        with progress.stage("fit", cost=total * 0.1) as stage:
            try:
                result = calibrate_fleet(start, accumulator, method=args.method,
                                         noise_std=args.noise, force=args.force)
            except CalibrationError as exc:
                raise BadData(str(exc)) from None
            except ValueError as exc:
                raise BadData(f"the data cannot support a calibration ({exc}): are the two "
                              "accelerometers distinct channels of one drive?") from None
            unknown = [line.strip() for line in result.summary() if _NON_FINITE.search(line)]
            if unknown:
                raise BadData("the calibration is refused: not every number of the summary "
                              f"is finite: {'; '.join(unknown)}; nothing written")
            stage.done(f"{result.kind} {result.method} calibration from "
                       f"{accumulator.hours:.3g} h of {len(args.input)} drive(s)")
        write_gain_file(staged.path(args.output), result.gain_file)
        staged.commit()
    if not args.quiet:
        for line in result.summary():
            say(line)
        say(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
