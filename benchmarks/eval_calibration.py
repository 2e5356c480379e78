"""Evaluate calibration the way issue 10 is judged, on cars the calibration has not seen.

Two nonlinear cars (asymmetric damper, progressive spring, bump stop, tyre lift-off;
``road_env.plants.NonlinearQuarterCar``): one 8-10 % off the thesis car, one 25-55 % off.
Each drives ISO C at 20 m/s, B at 12 m/s and D at 25 m/s for 30 s at the start file's
sample rate (500 Hz by default), with
0.05 m/s^2 accelerometer noise. Calibrate on one drive (blind, or reference with its
profile) from a start gain file on the thesis car, then run the streaming runtime
(:class:`road_env.runtime.StreamingRecoverer`) with the calibrated file on the car's other
two drives. Scores per test drive: relative RMS error in 1-20 Hz (zero-phase band-pass of
both roads after the runtime's high-pass), correlation there, and the mean relative IRI
error per 100 m; the table shows the mean over the 6 (calibration, test) pairs per car.

Run:  PYTHONPATH=$PWD python benchmarks/eval_calibration.py [--start GAINS.json]
          [--observer-reference]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.signal

import road_env
from road_env.calibration import Drive, calibrate
from road_env.filters import HighPass
from road_env.gainfile import GainFile, read_gain_file
from road_env.iri import iri
from road_env.plants import NonlinearQuarterCar
from road_env.runtime import StreamingRecoverer
from road_env.tyre_force import TyreForceRecovery
from road_env.vehicle import THESIS_CAR, QuarterCar

T = THESIS_CAR
CARS = {
    "near (8-10 % off)": QuarterCar(ms=T.ms * 1.09, mu=T.mu * 0.91, ks=T.ks * 1.08,
                                    cs=T.cs * 0.90, kt=T.kt * 1.10),
    "far (25-55 % off)": QuarterCar(ms=T.ms * 1.30, mu=T.mu * 1.40, ks=T.ks * 0.70,
                                    cs=T.cs * 1.50, kt=T.kt * 0.75),
}
DRIVES = (("C", 20.0, 11), ("B", 12.0, 12), ("D", 25.0, 13))
FS, DURATION, NOISE = 500.0, 30.0, 0.05
SKIP_S = 3.0  # not scored at each end: the runtime's start and its last held rows


def make_drives(car: QuarterCar) -> list[road_env.RoadSet]:
    plant = NonlinearQuarterCar(car=car)
    out = []
    for road_class, speed, seed in DRIVES:
        spec = road_env.Randomisation(road_classes=(road_class,), speed_range=(speed, speed),
                                      parameter_spread=0.0, noise_std=NOISE)
        out.append(road_env.draw_road_set(np.random.default_rng(seed), 1, duration=DURATION,
                                          fs=FS, sensors="both", randomisation=spec,
                                          plant=plant))
    return out


def run_runtime(gain_file: GainFile, measured: np.ndarray) -> np.ndarray:
    recoverer = StreamingRecoverer(gain_file)
    columns = [0, 1] if gain_file.sensors == "both" else [0]
    t = np.arange(measured.shape[-1]) / gain_file.sample_rate_hz
    rows = np.concatenate([recoverer.push(measured[columns].T, t), recoverer.finish()])
    return rows[:, 1]


def scores(recovered: np.ndarray, road: np.ndarray, speed: float) -> tuple[float, ...]:
    truth = HighPass().zero_phase(road, FS)
    sos = scipy.signal.butter(4, [1.0, 20.0], "bandpass", fs=FS, output="sos")
    window = slice(round(SKIP_S * FS), road.size - round(SKIP_S * FS))
    e = scipy.signal.sosfiltfilt(sos, recovered)[window]
    t = scipy.signal.sosfiltfilt(sos, truth)[window]
    rel = float(np.sqrt(np.sum((e - t) ** 2) / np.sum(t ** 2)))
    corr = float(np.corrcoef(e, t)[0, 1])
    iri_rec = iri(recovered[window], speed / FS, segment_length=100.0).segment_iri
    iri_true = iri(truth[window], speed / FS, segment_length=100.0).segment_iri
    return rel, corr, float(np.mean(np.abs(iri_rec - iri_true) / iri_true))


def main() -> None:
    global FS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observer-reference", action="store_true",
                        help="also the observer's reference calibration (optimiser; slow)")
    parser.add_argument("--budget", type=int, default=200,
                        help="evaluations of the observer's reference calibration")
    parser.add_argument("--start", metavar="GAINS.json",
                        help="start gain file (the judging's: the one "
                             "`python -m optimizers.compare --sensors both --export` writes), "
                             "the start of its structure's rows; the other structure starts "
                             "from the thesis car (observer: G = 1, H = [3, 30])")
    args = parser.parse_args()
    given = read_gain_file(args.start) if args.start else None
    FS = given.sample_rate_hz if given else FS  # the drives are at the start file's rate
    # The start file is the start of its own structure's rows (compare --sensors both
    # --export writes a tyre-force file when that structure wins); the other structure
    # starts from the thesis car at the same rate and high-pass.
    highpass = given.highpass if given else HighPass()
    start_observer = (given if given and given.method == "observer" else
                      GainFile.create(THESIS_CAR, "both", 1.0, [3.0, 30.0], FS,
                                      highpass=highpass))
    start_tyre = (given if given and given.method == "tyre-force" else
                  GainFile.create_tyre_force(THESIS_CAR, FS, highpass=highpass))
    cases = [("tyre-force", "nominal", None), ("tyre-force", "blind", False),
             ("tyre-force", "reference", True), ("tyre-force", "true ratios", "true"),
             ("observer", "nominal", None), ("observer", "blind", False)]
    if args.observer_reference:
        cases.append(("observer", "reference", True))
    print("| car | recovery | calibration | rel. RMS 1-20 Hz mean / worst | correlation mean "
          "/ worst | IRI error per 100 m mean / worst | calibrate s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for car_name, car in CARS.items():
        sets = make_drives(car)
        for method, kind, reference in cases:
            start = start_tyre if method == "tyre-force" else start_observer
            results, seconds = [], []
            for k, rs in enumerate(sets):
                if reference is None:
                    gain_file = start
                elif reference == "true":  # the floor: the car's own ratios (the recovery's
                    # b less the first-order hold's dt^2/12, as calibration reports it)
                    gain_file = GainFile.create_tyre_force(
                        car, FS, TyreForceRecovery((car.ms / car.kt, car.mu / car.kt
                                                    - 1.0 / (12.0 * FS * FS)),
                                                   start.tyre_force.leak),
                        highpass=start.highpass)
                else:
                    drive = Drive(rs.measured[0], FS, "both", float(rs.speeds[0]),
                                  rs.road[0] if reference else None, name=f"drive{k}")
                    t0 = time.perf_counter()
                    gain_file = calibrate(start, [drive], method=method,
                                          budget=args.budget).gain_file
                    seconds.append(time.perf_counter() - t0)
                for j, test in enumerate(sets):
                    if j == k:
                        continue
                    recovered = run_runtime(gain_file, test.measured[0])
                    results.append(scores(recovered, test.road[0], float(test.speeds[0])))
                if reference is None or reference == "true":
                    break
            r = np.array(results)
            spent = f"{np.mean(seconds):.2f}" if seconds else "-"
            print(f"| {car_name} | {method} | {kind} | {r[:, 0].mean():.4f} / "
                  f"{r[:, 0].max():.4f} | {r[:, 1].mean():.5f} / {r[:, 1].min():.5f} | "
                  f"{100 * r[:, 2].mean():.2f} / {100 * r[:, 2].max():.2f} % | {spent} |",
                  flush=True)


if __name__ == "__main__":
    main()
