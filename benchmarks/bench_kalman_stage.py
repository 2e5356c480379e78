"""Streaming speed of the fixed-lag Kalman smoother's stage against the observer's.

Gain files: the thesis car at 1 kHz, default high-pass in linear-phase mode; the observer
with the body-sensor problem's gains, the kalman file with the parameters
``compare --method kalman`` tunes (corner 3 Hz, lag 2 s: 2000 samples), and the same
kalman file carrying a 3:1 damper asymmetry (``kalman-switched``: the switched predictor,
a per-sample loop, :mod:`road_env.switched`). Both sensor sets.

For each: ``StreamingRecoverer.push`` on chunks of ``--chunk`` samples (after a warm-up
chunk; the whole pipeline, checks and high-pass included) and the stage alone
(``stage.process``), best of ``--repeats``, in samples/s. The named baseline is the
observer stage measured in the same run: the kalman lines print their ratio to it.
Target: the kalman stage streams >= 5 M samples/s chunked (the pipeline too); the
switched one is reported against the same baseline (its target is real time, which it
passes by orders of magnitude).

Then the training penalty per candidate on the comparison's default training drives (16 x
20 s at 500 Hz, ``optimizers.problem.ProblemSettings``): ``KalmanPenalty.batch`` against
the observer's ``TimeDomainPenalty.batch`` in the same run (``--candidates`` of each).

Run: ``PYTHONPATH=$PWD python benchmarks/bench_kalman_stage.py [--chunk N] [--repeats N]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import road_env
from road_env.gainfile import GainFile
from road_env.runtime import StreamingRecoverer
from road_env.runtime.stages import build_stage

FS = 1000.0
OBSERVER_GAINS = {"sprung": [300.0, 3.0], "both": [300.0, 3.0, 30.0]}
KALMAN_PARAMETERS = [3.0, 7e-4, 0.037, 2.0]
TARGET = 5e6


def best_of(function, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def rates(gain_file: GainFile, accel: np.ndarray, chunk: int, repeats: int
          ) -> tuple[float, float]:
    """Samples/s of the whole pipeline and of the stage alone, chunks of ``chunk``."""
    recoverer = StreamingRecoverer(gain_file)
    recoverer.push(accel[:chunk])  # warm-up: caches, page faults
    offset = [chunk]

    def push() -> None:
        start = offset[0] % (accel.shape[0] - chunk)
        recoverer.push(accel[start:start + chunk])
        offset[0] += chunk

    stage = build_stage(gain_file, gain_file.parameters)
    stage.process(accel[:chunk])

    def process() -> None:
        start = offset[0] % (accel.shape[0] - chunk)
        stage.process(accel[start:start + chunk])
        offset[0] += chunk

    return chunk / best_of(push, repeats), chunk / best_of(process, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--chunk", type=int, default=65536)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--candidates", type=int, default=20)
    args = parser.parse_args()
    n = 4 * args.chunk
    road_set = road_env.draw_road_set(np.random.default_rng(0), 1, duration=n / FS, fs=FS)
    print(f"chunks of {args.chunk} samples at {FS:g} Hz, best of {args.repeats}; M samples/s")
    print(f"  {'sensors':<8} {'structure':<15} {'pipeline':>9} {'stage':>9} "
          f"{'pipeline/observer':>18} {'stage/observer':>15}")
    worst = np.inf
    for sensors in ("sprung", "both"):
        accel = road_set.measured[0].T.copy() if sensors == "both" else \
            road_set.measured[0, :1].T.copy()
        files = {"observer": GainFile.create(road_env.THESIS_CAR, sensors,
                                             OBSERVER_GAINS[sensors][0],
                                             OBSERVER_GAINS[sensors][1:], FS),
                 "kalman": GainFile.create_kalman(road_env.THESIS_CAR, sensors, FS,
                                                  KALMAN_PARAMETERS),
                 "kalman-switched": GainFile.create_kalman(road_env.THESIS_CAR, sensors, FS,
                                                           KALMAN_PARAMETERS,
                                                           rebound_compression=3.0)}
        base = None
        for name, gain_file in files.items():
            pipeline, stage = rates(gain_file, accel, args.chunk, args.repeats)
            base = base or (pipeline, stage)
            ratios = (f"{pipeline / base[0]:18.2f} {stage / base[1]:15.2f}"
                      if name != "observer" else f"{'(baseline)':>18} {'':>15}")
            print(f"  {sensors:<8} {name:<15} {pipeline / 1e6:9.2f} {stage / 1e6:9.2f} {ratios}")
            if name == "kalman":
                worst = min(worst, pipeline)
    verdict = "meets" if worst >= TARGET else "MISSES"
    print(f"kalman pipeline, slowest sensor set: {worst / 1e6:.2f} M samples/s ({verdict} the "
          f"{TARGET / 1e6:g} M samples/s target)")
    penalties(args.candidates, args.repeats)


def penalties(count: int, repeats: int) -> None:
    """Milliseconds per candidate of the kalman and the observer training penalties."""
    from optimizers.problem import ProblemSettings
    from road_env.kalman_penalties import KalmanPenalty
    from road_env.penalties import TimeDomainPenalty

    print(f"training penalty per candidate (16 drives x 20 s at 500 Hz, {count} candidates, "
          f"best of {repeats}); ms")
    for sensors in ("sprung", "both"):
        settings = ProblemSettings(sensors=sensors)
        roads = settings.training_roads()
        observer = TimeDomainPenalty(roads, settings.car, highpass=settings.highpass)
        kalman = KalmanPenalty(roads, settings.car, highpass=settings.highpass)
        gains = np.tile([OBSERVER_GAINS[sensors]], (count, 1))
        parameters = np.tile([KALMAN_PARAMETERS], (count, 1))
        observer.batch(gains[:1])
        kalman.batch(parameters[:1])
        base = best_of(lambda o=observer, g=gains: o.batch(g), repeats) / count
        cost = best_of(lambda k=kalman, p=parameters: k.batch(p), repeats) / count
        print(f"  {sensors:<8} observer {1e3 * base:7.2f} (baseline)   kalman {1e3 * cost:7.2f}"
              f"   kalman/observer {cost / base:5.2f}")


if __name__ == "__main__":
    main()
