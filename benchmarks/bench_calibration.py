"""Time the calibrations on a 60 s drive at 1 kHz (issue 10's target: under 5 s on 2 cores).

Prints each calibration's best-of-N wall time and its ratio to the 5 s target, and to a
named baseline measured in the same run: the crude calibration the issue started from, a
21 x 21 grid of the ratios each scored by a Welch PSD of the recovered road and a straight
line in log-log over 0.6-40 Hz.

Run:  PYTHONPATH=$PWD python benchmarks/bench_calibration.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.signal

import road_env
from road_env.calibration import Drive, calibrate
from road_env.gainfile import GainFile
from road_env.vehicle import THESIS_CAR, QuarterCar

TARGET_S = 5.0
FS, DURATION = 1000.0, 60.0
CAR = QuarterCar(ms=560.0, mu=38.0, ks=15500.0, cs=1900.0, kt=182000.0)


def grid_baseline(drive: Drive, start: tuple[float, float], n: int = 21) -> tuple[float, float]:
    """The crude fit: recover for every grid point, Welch PSD, log-log line residual."""
    best, arg = np.inf, start
    for a in start[0] * np.geomspace(0.6, 1.6, n):
        for b in start[1] * np.geomspace(0.6, 1.6, n):
            road = road_env.TyreForceRecovery((a, b), leak=0.0).recover(drive.accelerations,
                                                                         drive.fs)
            f, psd = scipy.signal.welch(road, drive.fs, nperseg=4096)
            band = (f >= 0.6) & (f <= 40.0)
            x, y = np.log(f[band]), np.log(psd[band])
            residual = y - np.polyval(np.polyfit(x, y, 1), x)
            score = float(residual @ residual)
            if score < best:
                best, arg = score, (a, b)
    return arg


def best_of(repeat: int, job) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = job()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    spec = road_env.Randomisation(road_classes=("C",), speed_range=(20.0, 20.0),
                                  parameter_spread=0.0, noise_std=0.05)
    rs = road_env.draw_road_set(np.random.default_rng(1), 1, duration=DURATION, fs=FS, car=CAR,
                                randomisation=spec)
    blind = Drive(rs.measured[0], FS, "both", 20.0, name="drive")
    reference = Drive(rs.measured[0], FS, "both", 20.0, rs.road[0], name="drive")
    tyre = GainFile.create_tyre_force(THESIS_CAR, FS)
    observer = GainFile.create(THESIS_CAR, "both", 1.0, [3.0, 30.0], FS)
    start = (THESIS_CAR.ms / THESIS_CAR.kt, THESIS_CAR.mu / THESIS_CAR.kt)
    calibrate(tyre, [blind])  # warm-up: imports, caches
    baseline_s, grid = best_of(1, lambda: grid_baseline(blind, start))
    print(f"{DURATION:g} s drive at {FS:g} Hz; baseline: 21 x 21 Welch grid fit "
          f"{baseline_s:.2f} s (found a, b within {100 * abs(grid[0] / (CAR.ms / CAR.kt) - 1):.1f}"
          f" %, {100 * abs(grid[1] / (CAR.mu / CAR.kt) - 1):.1f} %)")
    jobs = {"blind tyre-force": lambda: calibrate(tyre, [blind]),
            "blind observer": lambda: calibrate(observer, [blind]),
            "reference tyre-force": lambda: calibrate(tyre, [reference])}
    for name, job in jobs.items():
        seconds, result = best_of(args.repeat, job)
        car = result.gain_file.car
        print(f"{name:22s} {seconds:6.3f} s   {seconds / TARGET_S:.3f} x the 5 s target   "
              f"{seconds / baseline_s:.3f} x the grid baseline   "
              f"ms/kt {100 * (car.ms / car.kt / (CAR.ms / CAR.kt) - 1):+.2f} %  "
              f"mu/kt {100 * (car.mu / car.kt / (CAR.mu / CAR.kt) - 1):+.2f} %")


if __name__ == "__main__":
    main()
