"""Blind calibration of one car from hours of its drives, streamed (issue 18 item 4).

A fleet's worth of drives of one nonlinear test car (``road_env.road_library.TEST_CARS``,
``--car``; asymmetric damper, progressive spring, bump stop, lift-off, its accelerometer
noise) at 500 Hz. Each drive, 4-8 minutes, is a city, rural or highway drive: speeds of
its kind (6-14, 12-22, 20-32 m/s) held 30-120 s and changed at 1-2 m/s^2 between, over a
road of its kind (city: ISO C or D, joints and potholes, ISO E spans that throw the tyre
off; rural: ISO C, a bent spectrum, waviness 3; highway: ISO B, jointed concrete, a bent
spectrum). So different speeds see different roads, as in a real fleet.

It prints, on one core (one BLAS/OpenMP thread):

* seconds per hour of data through the accumulator in memory
  (``SpectralAccumulator.push`` in 65536-sample chunks, then ``fit_fleet``), against
  numpy's FFT of the same samples in the same windows (the baseline);
* the same from CSV files through ``python -m road_env.calibrate --fleet`` in this
  process, against reading and parsing the files alone (``read_blocks`` +
  ``parse_block``, the baseline);
* peak memory (tracemalloc) of the command for ``--hours`` and for three times as much,
  and the accumulator's state;
* the ratios' errors against the truth and the stated one-sigma, the shares of windows
  dropped, and the runtime's recovery error on held-out drives (relative RMS 1-20 Hz as
  ``benchmarks/eval_road_set.py`` computes it) with the calibrated file, the true ratios
  and the start file;
* with ``--coverage N``: N smaller fleets (``--coverage-minutes``) per test car, and how
  many of their ratios lie within 2 sigma of the truth.

Run:  PYTHONPATH=$PWD python benchmarks/bench_fleet_calibration.py [--hours 1] [--car production]
          [--coverage 4] [--no-csv]
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import itertools  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from road_env import RoadProfile, iso8608_profile  # noqa: E402
from road_env import calibrate as calibrate_cli  # noqa: E402
from road_env.calibration import CalibrationError  # noqa: E402
from road_env.calibration.fleet import REPLICAS, SpectralAccumulator, fit_fleet  # noqa: E402
from road_env.cli_support import open_text, parse_block, read_blocks, read_header  # noqa: E402
from road_env.csv_format import rows_text  # noqa: E402
from road_env.gainfile import GainFile, read_gain_file, write_gain_file  # noqa: E402
from road_env.road_library import (  # noqa: E402
    TEST_CARS,
    TestCar,
    bent_profile,
    drive_profile,
    joint_and_pothole_events,
    jointed_concrete_profile,
    with_events,
)
from road_env.speed import SpeedProfile, sample_in_time  # noqa: E402
from road_env.tyre_force import TyreForceRecovery  # noqa: E402
from road_env.vehicle import THESIS_CAR  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import eval_calibration  # noqa: E402  (the runtime's scoring, reused)

FS = 500.0
SPACING = 0.02  # m
START = GainFile.create_tyre_force(THESIS_CAR, FS)
START_RATIOS = (THESIS_CAR.ms / THESIS_CAR.kt, THESIS_CAR.mu / THESIS_CAR.kt)
CHUNK = 65536

#: Drive kinds: speed range (m/s) and the roads driven.
KINDS = {
    "city": ((6.0, 14.0), ("iso-C", "iso-D", "joints", "rough")),
    "rural": ((12.0, 22.0), ("iso-C", "bent", "w3")),
    "highway": ((20.0, 32.0), ("iso-B", "concrete", "bent")),
}


def road(rng: np.random.Generator, kind: str, length: float) -> RoadProfile:
    """A road of ``kind`` of ``length`` m."""
    if kind.startswith("iso-"):
        return iso8608_profile(rng, kind[-1], length, SPACING)
    if kind == "bent":
        return bent_profile(rng, length, SPACING)
    if kind == "w3":
        return bent_profile(rng, length, SPACING, gd0="C", waviness_low=3.0,
                            waviness_high=3.0)
    if kind == "concrete":
        return jointed_concrete_profile(rng, length, SPACING, slab_length=4.5,
                                        slab_jitter=0.05)
    if kind == "joints":
        return with_events(iso8608_profile(rng, "B", length, SPACING),
                           joint_and_pothole_events(rng, length))
    if kind == "rough":  # ISO D with ISO E spans: the tyre leaves the road now and then
        base = iso8608_profile(rng, "D", length, SPACING)
        rough = iso8608_profile(rng, "E", length, SPACING)
        x = base.distance
        spans = (np.sin(2 * np.pi * x / 400.0) > 0.8).astype(float)
        return RoadProfile(x, base.elevation + spans * (rough.elevation - rough.elevation[0]),
                           base.band)
    raise ValueError(kind)


def fleet(rng: np.random.Generator, car: TestCar, hours: float
          ) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """Drives ``(name, measured (2, n), speed (n,))`` until ``hours`` of them."""
    left = hours * 3600.0
    k = 0
    while left > 1.0:
        kind = list(KINDS)[rng.integers(len(KINDS))]
        (low, high), roads = KINDS[kind]
        duration = min(left, float(rng.uniform(240.0, 480.0)))
        speeds, durations, total = [], [], 0.0
        while total < duration:
            speeds.append(float(np.exp(rng.uniform(math.log(low), math.log(high)))))
            durations.append(float(rng.uniform(30.0, 120.0)))
            total += durations[-1]
        changes = [max(abs(b - a) / rng.uniform(1.0, 2.0), 1.0)
                   for a, b in itertools.pairwise(speeds)] + [1.0]
        profile = SpeedProfile.segments(speeds, durations, transition_s=float(np.mean(changes)))
        length = float(profile.distance_at(np.array([duration]))[0]) + 50.0
        road_kind = roads[rng.integers(len(roads))]
        time_road = sample_in_time(road(rng, road_kind, length), profile, FS, duration)
        elevation = time_road.elevation - time_road.elevation[0]
        response = car.plant.simulate(elevation, FS)
        measured = response.accelerations + car.noise_std * rng.standard_normal(
            response.accelerations.shape)
        yield f"{k:03d}-{kind}-{road_kind}", measured, time_road.speed
        left -= duration
        k += 1


def accumulate(drives, *, chunk: int = CHUNK) -> tuple[SpectralAccumulator, float, float]:
    """The accumulator of ``drives`` and the seconds spent in it; and the seconds numpy's
    FFT of the same samples in the same windows takes."""
    acc = SpectralAccumulator(FS, START_RATIOS, THESIS_CAR.mu / THESIS_CAR.ms)
    spent = fft = 0.0
    for name, measured, speed in drives:
        t0 = time.perf_counter()
        for lo in range(0, measured.shape[1], chunk):
            acc.push(measured[:, lo:lo + chunk], speed[lo:lo + chunk], name=name)
        acc.end_drive()
        t1 = time.perf_counter()
        starts = np.arange(0, measured.shape[1] - acc.length + 1, acc.hop)
        for s in starts:
            np.fft.rfft(measured[:, s:s + acc.length], axis=-1)
        fft += time.perf_counter() - t1
        spent += t1 - t0
    return acc, spent, fft


def write_csv(folder: Path, drives) -> float:
    """The drives as the runtime's CSV (accelerations to 1e-5 m/s^2, speed to 1e-3 m/s, as
    a logger writes them); hours written."""
    seconds = 0.0
    for name, measured, speed in drives:
        n = measured.shape[1]
        rows = np.column_stack([np.round(np.arange(n) / FS, 4), np.round(measured[0], 5),
                                np.round(measured[1], 5), np.round(speed, 3)])
        with open(folder / f"{name}.csv", "w") as out:
            out.write("time,sprung_accel,unsprung_accel,speed\n")
            for lo in range(0, n, CHUNK):
                out.write(rows_text(rows[lo:lo + CHUNK]))
        seconds += n / FS
    return seconds / 3600.0


def parse_only(paths: list[Path]) -> float:
    """Seconds to read and parse the files alone (the baseline of the CSV path)."""
    t0 = time.perf_counter()
    for path in paths:
        with open_text(path) as source:
            header, index = read_header(source, str(path),
                                        ["time", "sprung_accel", "unsprung_accel", "speed"])
            columns = list(index.values())
            line = 2
            for lines in read_blocks(source, CHUNK, 1 << 16, str(path)):
                parse_block(lines, columns, len(header), line, True)
                line += len(lines)
    return time.perf_counter() - t0


def run_cli(paths: list[Path], output: Path, pattern: str) -> float:
    t0 = time.perf_counter()
    status = calibrate_cli.main(["--gains", str(output.parent / "start.json"), "--fleet",
                                 "--quiet", "--input", pattern, "--output", str(output)])
    if status != 0:
        raise SystemExit(f"calibrate --fleet exited {status}")
    return time.perf_counter() - t0


def peak_memory(pattern: str, output: Path) -> float:
    """MB at the peak of the command (tracemalloc)."""
    tracemalloc.start()
    try:
        calibrate_cli.main(["--gains", str(output.parent / "start.json"), "--fleet",
                            "--quiet", "--input", pattern, "--output", str(output)])
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


HELD_OUT = (("iso-C", 12.0), ("bent", 18.0), ("concrete", 25.0), ("joints", 15.0))


def held_out(rng: np.random.Generator, car: TestCar, gain_files: dict[str, GainFile]
             ) -> list[tuple[str, dict[str, float]]]:
    """Relative RMS error 1-20 Hz of the runtime on new roads, per gain file."""
    out = []
    for kind, speed in HELD_OUT:
        drive = drive_profile(rng, car, road(rng, kind, speed * 45.0), speed, FS, 40.0)
        scores = {label: eval_calibration.scores(
            eval_calibration.run_runtime(gain_file, drive.measured), drive.road, speed)[0]
            for label, gain_file in gain_files.items()}
        out.append((f"{kind} at {speed:g} m/s", scores))
    return out


def coverage(cars: list[str], fleets: int, minutes: float, seed: int) -> None:
    """Ratios within 2 sigma over ``fleets`` small fleets per car."""
    print(f"\ncoverage: {fleets} fleets of {minutes:g} min per car")
    print("| car | fleet | ms/kt error (sigma) | mu/kt error (sigma) | method |")
    print("| --- | --- | --- | --- | --- |")
    within = total = 0
    for name in cars:
        car = TEST_CARS[name]
        a_true, b_true = car.ratios(FS)
        for k in range(fleets):
            rng = np.random.default_rng(seed + 100 * k + 7)
            acc, _, _ = accumulate(fleet(rng, car, minutes / 60.0))
            try:
                fit = fit_fleet(acc, START_RATIOS)
            except CalibrationError as error:
                print(f"| {name} | {k} | refused: {error} | | |")
                continue
            za, zb = (fit.a - a_true) / fit.a_std, (fit.b - b_true) / fit.b_std
            within += (abs(za) <= 2) + (abs(zb) <= 2)
            total += 2
            print(f"| {name} | {k} | {100 * (fit.a / a_true - 1):+.1f} % "
                  f"({100 * fit.a_std / a_true:.1f} %, {za:+.1f} sigma) | "
                  f"{100 * (fit.b / b_true - 1):+.1f} % ({100 * fit.b_std / b_true:.1f} %, "
                  f"{zb:+.1f} sigma) | {fit.method} |")
    print(f"\nratios within 2 sigma: {within} of {total} "
          f"({100 * within / max(total, 1):.0f} %)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--car", default="production", choices=sorted(TEST_CARS))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-csv", action="store_true", help="the in-memory path only")
    parser.add_argument("--coverage", type=int, default=0, metavar="N",
                        help="N small fleets per test car: ratios within 2 sigma")
    parser.add_argument("--coverage-minutes", type=float, default=30.0)
    args = parser.parse_args(argv)
    car = TEST_CARS[args.car]
    a_true, b_true = car.ratios(FS)
    with threadpool_limits(1):
        print(f"car {car.name} ({car.note}); {args.hours:g} h of 500 Hz drives, one core")
        t0 = time.perf_counter()
        drives = list(fleet(np.random.default_rng(args.seed), car, args.hours))
        simulate = time.perf_counter() - t0
        hours = sum(m.shape[1] for _, m, _ in drives) / FS / 3600.0
        acc, spent, fft = accumulate(drives)
        t1 = time.perf_counter()
        fit = fit_fleet(acc, START_RATIOS)
        fitting = time.perf_counter() - t1
        print("\n| path | s per hour of data | baseline (same run) | s per hour | ratio |")
        print("| --- | --- | --- | --- | --- |")
        print(f"| in memory: accumulate + fit | {(spent + fitting) / hours:.2f} "
              f"(fit {fitting:.2f} s) | numpy rfft of the same windows | {fft / hours:.2f} | "
              f"{(spent + fitting) / max(fft, 1e-9):.1f} |")
        print(f"|  (simulating the drives) | {simulate / hours:.2f} | | | |")
        memory_rows = []
        if not args.no_csv:
            with tempfile.TemporaryDirectory() as tmp:
                folder = Path(tmp)
                write_gain_file(folder / "start.json", START)
                write_csv(folder, drives)
                paths = sorted(folder.glob("*.csv"))
                pattern = str(folder / "*.csv")
                output = folder / "cal.json"
                # Each timed twice, interleaved, the best kept (the first read warms the
                # page cache; the machine is shared).
                parse = seconds = math.inf
                for _ in range(2):
                    parse = min(parse, parse_only(paths))
                    seconds = min(seconds, run_cli(paths, output, pattern))
                print(f"| CSV: calibrate --fleet | {seconds / hours:.2f} | read + parse alone "
                      f"| {parse / hours:.2f} | {seconds / max(parse, 1e-9):.2f} |")
                cli_a = read_gain_file(output).tyre_force.a
                memory_rows.append((f"{hours:.3g} h", peak_memory(pattern, output)))
                more = folder / "more"
                more.mkdir()
                write_gain_file(more / "start.json", START)
                write_csv(more, drives)
                rng = np.random.default_rng(args.seed + 1)
                write_csv(more, ((f"b{n}", m, v) for n, m, v in fleet(rng, car, 2 * hours)))
                memory_rows.append((f"{3 * hours:.3g} h", peak_memory(str(more / "*.csv"),
                                                                      more / "cal.json")))
            print(f"\n(calibrate --fleet wrote ms/kt {cli_a:.6g}, the in-memory fit "
                  f"{fit.a:.6g})")
        if memory_rows:
            print("\n| data | peak memory of calibrate --fleet (tracemalloc) |")
            print("| --- | --- |")
            for label, mb in memory_rows:
                print(f"| {label} | {mb:.1f} MB |")
        print(f"\naccumulator state: {acc.state_nbytes / 1e3:.0f} kB, {len(acc.bins)} speed "
              f"bins x {acc.frequencies.size} frequencies x 4 spectra x {REPLICAS} replicas")
        print(f"\n{fit.describe()}")
        print("\n| ratio | true | calibrated | error | stated 1 sigma | error / sigma |")
        print("| --- | --- | --- | --- | --- | --- |")
        for label, value, std, true in (("ms/kt", fit.a, fit.a_std, a_true),
                                        ("mu/kt", fit.b, fit.b_std, b_true)):
            print(f"| {label} | {true:.5g} | {value:.5g} | {100 * (value / true - 1):+.2f} % | "
                  f"{100 * std / true:.2f} % | {(value - true) / std:+.2f} |")
        calibrated = GainFile.create_tyre_force(START.car, FS, TyreForceRecovery(
            (fit.a, fit.b), START.tyre_force.leak))
        truth = GainFile.create_tyre_force(START.car, FS, TyreForceRecovery(
            (a_true, b_true), START.tyre_force.leak))
        rows = held_out(np.random.default_rng(args.seed + 2), car,
                        {"calibrated": calibrated, "true ratios": truth, "start": START})
        print("\n| held-out drive | calibrated | true ratios | start file |")
        print("| --- | --- | --- | --- |")
        for label, scores in rows:
            print(f"| {label} | {scores['calibrated']:.4f} | {scores['true ratios']:.4f} | "
                  f"{scores['start']:.4f} |")
        if args.coverage:
            coverage(sorted(TEST_CARS), args.coverage, args.coverage_minutes, args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
