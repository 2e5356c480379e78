"""Tyre lift-off on the rough test courses: the runtime's airborne spans, bridged or not.

The measured test courses (``road_env.road_library.profile_paths``, IRI over 10 m/km: the
KRC ride courses of ``$ROAD_ENV_PROFILES``; ``--profiles`` names others) are driven by the
test cars (``road_env.road_library.TEST_CARS``: nonlinear, lift-off, noise) at 500 Hz. Per
course and car: a reference calibration (``road_env.calibration.calibrate`` with the
surveyed road, both accelerometers, tyre-force) from one drive at ``--calibration-speed``,
then the streaming runtime with the calibrated file on other drives (other noise) at each
of ``--speeds``, with the lift-off bridge (``road_env.runtime.airborne``) and without it
(``bridge=False``). The runtime's ``airborne`` column gives the spans.

Scores per drive (relative RMS error in 1-20 Hz, as ``benchmarks/eval_road_set.py``:
zero-phase band-pass of both roads after the high-pass, 3 s at each end left out):

* ``all``: over every sample;
* ``outside`` / ``inside``: the same error over the samples outside / inside the spans
  (each relative to the true road's band-passed energy there); the band-pass spreads what
  goes wrong inside a span over about a second around it;
* ``outside own``: the error made outside the spans only (the error zeroed inside the
  spans before the band-pass): what the noise and the high-pass's spreading leave;
* ``road known``: offline, the runtime's recovery with the true road's shape under the
  flying wheel (the span's error bridged linearly between its edges): what a perfect
  bridge would leave;
* ``floor``: what the accelerometer noise alone leaves
  (``road_env.calibration.noise_floor``, true ratios);
* ``ms/kt, mu/kt error``: the reference calibration's ratios against the car's, in % and
  in its stated sigmas, and the share of the calibration drive it left out as lift-off.

``--weights W ...`` adds one column per chord weight of the bridge
(``road_env.runtime.airborne.bridge_fill``, offline on the runtime's spans: the stream
equals it but for the far taps of rows written while a span was open): ``all`` with that
weight, the rest of the bridge being the fall to the landing level.

Run:  ROAD_ENV_PROFILES=DIR python benchmarks/eval_liftoff.py [--speeds 3 5]
          [--calibration-speed 5] [--cars production compact van] [--profiles FILES]
          [--duration 60] [--weights 0 0.25 0.5 0.75 1]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.signal

from road_env import HighPass, iri_of_profile
from road_env.calibration import CalibrationError, Drive, calibrate
from road_env.calibration.noise_floor import noise_floor
from road_env.gainfile import GainFile
from road_env.linear_phase import linear_phase_filter
from road_env.road_library import TEST_CARS, drive_profile, profile_paths
from road_env.runtime import StreamingRecoverer
from road_env.runtime.airborne import bridge_fill
from road_env.tyre_force import TyreForceRecovery
from road_env.vehicle import THESIS_CAR

sys.path.insert(0, str(Path(__file__).resolve().parent))
import eval_road_set  # the courses' trimming and the IRI threshold

FS = 500.0
SKIP_S = 3.0


def band(x: np.ndarray) -> np.ndarray:
    sos = scipy.signal.butter(4, [1.0, 20.0], "bandpass", fs=FS, output="sos")
    return scipy.signal.sosfiltfilt(sos, x)


def split_scores(recovered: np.ndarray, road: np.ndarray, spans: np.ndarray
                 ) -> dict[str, float]:
    """``all``, ``outside``, ``inside`` and ``outside own`` (see the module docstring)."""
    truth = HighPass().zero_phase(road, FS)
    window = slice(round(SKIP_S * FS), road.size - round(SKIP_S * FS))
    e, t, inside = band(recovered)[window], band(truth)[window], spans[window]
    own = band(np.where(spans, 0.0, recovered - truth))[window]

    def rel(x: np.ndarray, ref: np.ndarray) -> float:
        return float(np.sqrt(np.sum(x ** 2) / np.sum(ref ** 2))) if ref.size else 0.0

    return {"all": rel(e - t, t), "outside": rel((e - t)[~inside], t[~inside]),
            "inside": rel((e - t)[inside], t[inside]), "own": rel(own[~inside], t[~inside])}


def road_known(recovery: TyreForceRecovery, gain_file: GainFile, measured: np.ndarray,
               road: np.ndarray, spans: np.ndarray) -> float:
    """Offline: the recovery with the true road's shape under the flying wheel."""
    raw = recovery.recover(measured, FS)
    error = raw - road
    edges = np.diff(np.concatenate([[0], spans.astype(np.int8), [0]]))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                           strict=True):
        left = error[start - 1] if start else error[min(stop, error.size - 1)]
        right = error[stop] if stop < error.size else left
        u = np.arange(1, stop - start + 1) / (stop - start + 1)
        error[start:stop] = left + (right - left) * u
    filtered = linear_phase_filter(road + error, gain_file.highpass, FS,
                                   gain_file.filter.latency_samples)
    return split_scores(filtered, road, spans)["all"]


def bridged_offline(gain_file: GainFile, measured: np.ndarray, spans: np.ndarray,
                    weight: float) -> np.ndarray:
    """The recovery bridged over ``spans`` with chord weight ``weight``, high-passed."""
    raw = gain_file.tyre_force.recover(measured, FS)
    out = raw.copy()
    edges = np.diff(np.concatenate([[0], spans.astype(np.int8), [0]]))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                           strict=True):
        left = float(raw[start - 1]) if start else None
        right = float(raw[stop]) if stop < raw.size else None
        u = np.arange(1, stop - start + 1) / (stop - start + 1)
        out[start:stop] = bridge_fill(raw[start:stop], u, left, right, weight)
    return linear_phase_filter(out, gain_file.highpass, FS, gain_file.filter.latency_samples)


def run(gain_file: GainFile, measured: np.ndarray, bridge: bool) -> np.ndarray:
    recoverer = StreamingRecoverer(gain_file, bridge=bridge, airborne_column=True)
    t = np.arange(measured.shape[-1]) / FS
    return np.vstack([recoverer.push(measured.T, t), recoverer.finish()])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[3.0, 5.0])
    parser.add_argument("--calibration-speed", type=float, default=5.0)
    parser.add_argument("--cars", nargs="+", choices=sorted(TEST_CARS),
                        default=list(TEST_CARS))
    parser.add_argument("--profiles", nargs="*", type=Path, default=None)
    parser.add_argument("--duration", type=float, default=60.0, help="s per drive, at most")
    parser.add_argument("--seed", type=int, default=18)
    parser.add_argument("--weights", type=float, nargs="*", default=[],
                        help="chord weights of the bridge to compare (offline)")
    args = parser.parse_args(argv)
    paths = profile_paths() if args.profiles is None else args.profiles
    courses = {}
    for name, (profile, _) in eval_road_set.measured_roads(list(paths)).items():
        roughness = float(np.mean(iri_of_profile(profile, segment_length=min(
            100.0, float(profile.distance[-1]))).segment_iri))
        if roughness > eval_road_set.COURSE_IRI:
            courses[name.removeprefix("measured:")] = profile
    if not courses:
        print("no test courses (give --profiles or set ROAD_ENV_PROFILES)", file=sys.stderr)
        return 2
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    print(f"Reference calibration from one drive at {args.calibration_speed:g} m/s, the "
          f"runtime on other drives (other noise) at {', '.join(map('{:g}'.format, args.speeds))}"
          f" m/s, up to {args.duration:g} s at {FS:g} Hz; relative RMS error 1-20 Hz\n")
    print("| course | car | m/s | airborne % (true, found) | all: no bridge | all: bridge | "
          "outside: no bridge | outside: bridge | inside: no bridge | inside: bridge | "
          "outside own: no bridge | outside own: bridge | road known | floor | "
          "ms/kt, mu/kt error % (sigmas); left out |"
          + "".join(f" chord {w:g} |" for w in args.weights))
    print("| --- " * (15 + len(args.weights)) + "|")
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    for course, profile in courses.items():
        def seconds(speed: float, profile=profile) -> float:
            return min(args.duration, float(profile.distance[-1]) / speed - 0.1)

        for car_name in args.cars:
            car = TEST_CARS[car_name]
            calibration = drive_profile(rng, car, profile, args.calibration_speed, FS,
                                        seconds(args.calibration_speed))
            try:
                cal = calibrate(start, [Drive(calibration.measured, FS, "both",
                                              args.calibration_speed, road=calibration.road,
                                              name=f"{course} {args.calibration_speed:g} m/s")],
                                method="tyre-force")
                gain_file, how = cal.gain_file, "reference"
                a0, b0 = car.ratios(FS)
                (a, a_std), (b, b_std) = cal.parameters["ms/kt"], cal.parameters["mu/kt"]
                ratio_cell = (f"{100 * (a / a0 - 1):+.2f} ({(a - a0) / a_std:+.1f}), "
                              f"{100 * (b / b0 - 1):+.2f} ({(b - b0) / b_std:+.1f}); "
                              f"{cal.extra.get('tyre lift-off dropped', '?')}")
            except (CalibrationError, ValueError) as error:
                print(f"  {course} x {car_name}: reference calibration refused ({error}); "
                      "the true ratios instead", file=sys.stderr)
                gain_file = GainFile.create_tyre_force(
                    THESIS_CAR, FS, TyreForceRecovery(car.ratios(FS), start.tyre_force.leak))
                how = "true ratios"
                ratio_cell = "refused"
            true = TyreForceRecovery(car.ratios(FS), gain_file.tyre_force.leak)
            for speed in args.speeds:
                drive = drive_profile(rng, car, profile, speed, FS, seconds(speed))
                truth = car.plant.simulate(drive.road, FS).airborne
                plain, bridged = run(gain_file, drive.measured, False), run(
                    gain_file, drive.measured, True)
                spans = bridged[:, 2] > 0
                s0 = split_scores(plain[:, 1], drive.road, spans)
                s1 = split_scores(bridged[:, 1], drive.road, spans)
                known = road_known(gain_file.tyre_force, gain_file, drive.measured,
                                   drive.road, spans)
                floor = noise_floor(true, drive.measured, FS, car.noise_std)
                cells = [f"{s0[k]:.3f} | {s1[k]:.3f}" for k in ("all", "outside", "inside",
                                                                  "own")]
                cells += [f"{split_scores(bridged_offline(gain_file, drive.measured, spans, w), drive.road, spans)['all']:.3f}"  # noqa: E501
                          for w in args.weights]
                weights = cells[4:]
                cells = cells[:4]
                print(f"| {course} | {car_name}{'' if how == 'reference' else ' (true)'} | "
                      f"{speed:g} | {100 * truth.mean():.2f}, {100 * spans.mean():.2f} | "
                      f"{' | '.join(cells)} | {known:.3f} | {floor:.3f} | {ratio_cell} |"
                      + "".join(f" {w} |" for w in weights), flush=True)
            print(f"  {course} x {car_name} done, {time.perf_counter() - t0:.0f} s",
                  file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
