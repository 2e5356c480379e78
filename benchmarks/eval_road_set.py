"""Drive the test cars over the road library and score the tyre-force recovery.

Road kinds (``road_env.road_library``): an ISO 8608 road (class C, waviness 2: the world
the blind prior assumes), a power law of waviness 3, two bent spectra, jointed concrete,
bridge joints and potholes on an ISO B road, and every measured profile that
``road_env.road_library.profile_paths`` lists (``../shared/data/road-profiles`` beside the
checkout and ``$ROAD_ENV_PROFILES``, or ``--profiles``), driven from just before their flat
lead-ins end: roads at ``--speeds``, rough test courses (IRI over 10 m/km) at
``--course-speeds``. Cars: ``road_env.road_library.TEST_CARS``
(nonlinear, lift-off, noise), at 500 Hz. Each car drives each synthetic road at each
speed for ``--duration`` s (the one-drive columns), and one stretch of it at every speed
(``--stretch`` s at the slowest) for the joint calibration from all speeds; each measured
profile over one stretch at every speed (``--measured-duration`` s at the slowest) for
both: the speed criterion compares one stretch of road at several speeds.

For each drive, the relative RMS error in 1-20 Hz (``benchmarks/eval_calibration.py``'s
``scores``: zero-phase band-pass of both roads after the high-pass, the ends left out) of

* ``true``: the tyre-force recovery with the true car's ratios (the reference: what a
  perfect calibration gives, both accelerometers);
* ``blind 1``: the blind calibration (``road_env.calibration.calibrate`` from the thesis
  car, its ISO 8608 power-law prior) from that drive alone, scored on it;
* ``blind all``: the blind calibration from the car's drives at every speed of that road
  jointly, scored on each;
* ``floor``: the error the accelerometer noise alone leaves
  (``road_env.calibration.noise_floor``, the true ratios, the true noise level);

with the blind ratios' errors against the truth and the stated one-sigma. A cell
``refused`` is a CalibrationError, or a ValueError where the blind fit drove a ratio out of
the gain file's range (``calibrate`` does not catch that today); the reasons are printed
below the table. The table shows
the mean over the speeds (worst in brackets).

Run:  python benchmarks/eval_road_set.py [--speeds 8 15 25] [--course-speeds 3 5]
          [--duration 30] [--stretch 45] [--measured-duration 60] [--cars compact production]
          [--kinds iso bent concrete] [--profiles DIR_OR_FILE] [--runtime]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from road_env import HighPass, RoadProfile, iri_of_profile, iso8608_profile
from road_env.calibration import CalibrationError, Drive, calibrate
from road_env.calibration.noise_floor import noise_floor
from road_env.gainfile import GainFile
from road_env.road_library import (
    TEST_CARS,
    bent_profile,
    drive_profile,
    joint_and_pothole_events,
    jointed_concrete_profile,
    profile_metadata,
    profile_paths,
    read_profile,
    with_events,
)
from road_env.road_library.profiles import SUFFIXES
from road_env.tyre_force import TyreForceRecovery
from road_env.vehicle import THESIS_CAR

sys.path.insert(0, str(Path(__file__).resolve().parent))
import eval_calibration  # the scoring of issue 10, reused

FS = eval_calibration.FS
SPACING = 0.01  # m: finer than every speed's distance per sample (8 m/s: 0.016 m)
#: IRI (m/km) above which a measured profile is a rough test course, driven at
#: ``--course-speeds`` (a paved road in poor condition is 4-8; unpaved roads reach 10-20).
COURSE_IRI = 10.0

RoadMaker = Callable[[np.random.Generator, float], RoadProfile]
#: Synthetic road kinds: name -> (maker of a road of a length, short description).
SYNTHETIC: dict[str, tuple[RoadMaker, str]] = {
    "iso": (lambda rng, length: iso8608_profile(rng, "C", length, SPACING),
            "ISO 8608 class C, w = 2"),
    "w3": (lambda rng, length: bent_profile(rng, length, SPACING, gd0="C", waviness_low=3.0,
                                            waviness_high=3.0),
           "power law, class C at n0, w = 3"),
    "bent": (lambda rng, length: bent_profile(rng, length, SPACING),
             "bent: w 2 -> 3.2 at 0.4 c/m, Gd(n0) 35e-6 (issue 18's surveyed road)"),
    "bent-1.5": (lambda rng, length: bent_profile(rng, length, SPACING, gd0=128e-6,
                                                  n_break=0.2, waviness_low=1.5,
                                                  waviness_high=3.5),
                 "bent: w 1.5 -> 3.5 at 0.2 c/m, Gd(n0) 128e-6"),
    "concrete": (lambda rng, length: jointed_concrete_profile(rng, length, SPACING,
                                                              slab_length=4.5,
                                                              slab_jitter=0.05),
                 "jointed concrete: 4.5 m slabs, 2 mm curl and faulting, ISO A"),
    "joints": (lambda rng, length: with_events(
                   iso8608_profile(rng, "B", length, SPACING),
                   joint_and_pothole_events(rng, length)),
               "ISO B with bridge joints every 60 m and a pothole per 100 m"),
}


def measured_roads(paths: list[Path]) -> dict[str, tuple[RoadProfile, str]]:
    """The measured profiles, by file stem, with their description; each from 5 m before
    its first departure from its starting level (test courses have flat lead-ins)."""
    roads = {}
    for path in paths:
        profile = read_profile(path)
        moved = np.flatnonzero(profile.elevation != profile.elevation[0])
        first = max(0, int(moved[0]) - round(5.0 / profile.spacing)) if moved.size else 0
        last = int(moved[-1]) + 1 if moved.size else profile.distance.size
        trimmed = RoadProfile(profile.distance[first:last] - profile.distance[first],
                              profile.elevation[first:last], profile.band)
        meta = profile_metadata(path)
        text = (meta.get("comment") or meta.get("source") or str(path)).splitlines()[0]
        roads[f"measured:{path.stem}"] = (trimmed, f"{path}: {text}, "
                                                   f"{trimmed.distance[-1]:.0f} m driven")
    return roads


def recover(recovery: TyreForceRecovery, measured: np.ndarray, runtime: bool,
            start: GainFile) -> np.ndarray:
    """The recovered road, high-passed as the runtime's output is."""
    if runtime:
        gain_file = GainFile.create_tyre_force(start.car, FS, recovery,
                                               highpass=start.highpass)
        return eval_calibration.run_runtime(gain_file, measured)
    return HighPass().zero_phase(recovery.recover(measured, FS), FS)


def evaluate(kind: str, profile_for: Callable[[float], RoadProfile], car_name: str,
             speeds: list[float], duration: float, runtime: bool, seed: int,
             same_section: bool = False, stretch_s: float | None = None
             ) -> tuple[dict, list[str]]:
    """Scores of one car on one road kind at every speed; and the refusals' reasons.

    ``duration`` s per drive at each speed (with ``same_section``, at the slowest speed,
    the same stretch at every speed). The joint calibration from all speeds uses those
    drives, or with ``stretch_s`` drives of their own over one stretch (``stretch_s`` s at
    the slowest speed), as the speed criterion needs."""
    car = TEST_CARS[car_name]
    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    true = TyreForceRecovery(car.ratios(FS), start.tyre_force.leak)
    a_true, b_true = car.ratios(FS)
    rng = np.random.default_rng(seed)
    drives, rows, reasons = [], [], []
    for speed in speeds:
        profile = profile_for(speed)
        length = float(profile.distance[-1])
        # A measured profile is one stretch of road: every speed drives the same stretch
        # (``duration`` s at the slowest speed, at most the profile), as the speed
        # criterion needs; a synthetic road is stationary, driven ``duration`` s at each.
        seconds = (min(duration * min(speeds), length - 0.1 * max(speeds)) / speed
                   if same_section else min(duration, length / speed - 0.1))
        if seconds < 12.0:
            reasons.append(f"{kind} at {speed:g} m/s: the profile holds {length / speed:.3g} s, "
                           f"under the 12 s a drive needs here")
            continue
        drive = drive_profile(rng, car, profile, speed, FS, seconds)
        drives.append(drive)
        row = {"speed": speed, "airborne": drive.airborne_share,
               "true": eval_calibration.scores(recover(true, drive.measured, runtime, start),
                                               drive.road, speed)[0],
               "floor": noise_floor(true, drive.measured, FS, car.noise_std)}
        try:
            cal = calibrate(start, [Drive(drive.measured, FS, "both", speed,
                                          name=f"{kind} {speed:g} m/s")], method="tyre-force")
        except (CalibrationError, ValueError) as error:  # ValueError: see the docstring
            row["blind1"] = math.nan
            reasons.append(f"{kind}, {car_name}, {speed:g} m/s, blind 1: "
                           f"{type(error).__name__}: {error}")
        else:
            (a, a_std), (b, b_std) = cal.parameters["ms/kt"], cal.parameters["mu/kt"]
            row.update(blind1=eval_calibration.scores(
                recover(cal.gain_file.tyre_force, drive.measured, runtime, start), drive.road,
                speed)[0], a_err=a / a_true - 1, b_err=b / b_true - 1, a_std=a_std / a_true,
                b_std=b_std / b_true, waviness=cal.spectrum.waviness[0])
        rows.append(row)
    if stretch_s is not None and len(drives) > 1:
        distance = stretch_s * min(speeds)
        drives = [drive_profile(rng, car, profile_for(d.speed), d.speed, FS,
                                distance / d.speed) for d in drives]
    joint = {"blind_all": math.nan}
    if len(drives) > 1:
        try:
            cal = calibrate(start, [Drive(d.measured, FS, "both", d.speed,
                                          name=f"{kind} {d.speed:g} m/s") for d in drives],
                            method="tyre-force")
        except (CalibrationError, ValueError) as error:
            reasons.append(f"{kind}, {car_name}, all speeds, blind: "
                           f"{type(error).__name__}: {error}")
        else:
            (a, a_std), (b, b_std) = cal.parameters["ms/kt"], cal.parameters["mu/kt"]
            errors = [eval_calibration.scores(recover(cal.gain_file.tyre_force, d.measured,
                                                      runtime, start), d.road, d.speed)[0]
                      for d in drives]
            joint = {"blind_all": float(np.mean(errors)), "blind_all_worst": max(errors),
                     "a_err": a / a_true - 1, "b_err": b / b_true - 1,
                     "a_std": a_std / a_true, "b_std": b_std / b_true}
    return {"rows": rows, "joint": joint}, reasons


def cell(rows: list[dict], key: str, fmt: str = "{:.3f}") -> str:
    values = [r[key] for r in rows if key in r and math.isfinite(r[key])]
    if not values:
        return "refused" if rows else "-"
    text = fmt.format(float(np.mean(values)))
    refused = sum(1 for r in rows if key in r and not math.isfinite(r[key]))
    worst = f" ({fmt.format(max(values))})" if len(values) > 1 else ""
    return text + worst + (f", {refused} refused" if refused else "")


def ratio_cell(err: float, std: float) -> str:
    return f"{100 * err:+.0f} +- {100 * std:.0f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[8.0, 15.0, 25.0],
                        help="m/s (default 8 15 25)")
    parser.add_argument("--course-speeds", type=float, nargs="+", default=[3.0, 5.0],
                        help=f"m/s on measured profiles of IRI over {COURSE_IRI:g} m/km "
                             f"(rough test courses; default 3 5); smoother ones at --speeds")
    parser.add_argument("--duration", type=float, default=30.0,
                        help="s per drive on a synthetic road, at each speed")
    parser.add_argument("--stretch", type=float, default=45.0,
                        help="s at the slowest speed of the one stretch of a synthetic road "
                             "driven at every speed for the joint calibration")
    parser.add_argument("--measured-duration", type=float, default=60.0,
                        help="s per drive on a measured profile at the slowest speed (the "
                             "same stretch at every speed), at most its length")
    parser.add_argument("--cars", nargs="+", choices=sorted(TEST_CARS),
                        default=list(TEST_CARS))
    parser.add_argument("--kinds", nargs="+", choices=sorted(SYNTHETIC), default=list(SYNTHETIC),
                        help="synthetic road kinds")
    parser.add_argument("--profiles", nargs="*", type=Path, default=None,
                        help="measured profile files or directories (default: "
                             "road_env.road_library.profile_paths())")
    parser.add_argument("--runtime", action="store_true",
                        help="recover with the streaming runtime instead of offline")
    parser.add_argument("--seed", type=int, default=18)
    args = parser.parse_args(argv)
    if args.profiles is None:
        paths = profile_paths()
    else:
        paths = []
        for p in args.profiles:
            paths += sorted(q for q in p.iterdir() if q.suffix in SUFFIXES) if p.is_dir() \
                else [p]
    roads: dict[str, tuple[Callable[[float], RoadProfile], str, list[float], float]] = {}
    for k, kind in enumerate(args.kinds):
        maker, text = SYNTHETIC[kind]
        # One road per kind, long enough for the fastest drive and the stretch, the same
        # at every speed.
        road = maker(np.random.default_rng(args.seed + k),
                     max(max(args.speeds) * args.duration,
                         min(args.speeds) * args.stretch) + 10.0)
        roads[kind] = (lambda speed, road=road: road, text, args.speeds, args.duration)
    for name, (profile, source) in measured_roads(paths).items():
        roughness = float(np.mean(iri_of_profile(profile, segment_length=min(
            100.0, float(profile.distance[-1]))).segment_iri))
        speeds = args.course_speeds if roughness > COURSE_IRI else args.speeds
        roads[name] = (lambda speed, profile=profile: profile,
                       f"{source}, IRI {roughness:.1f} m/km", speeds, args.measured_duration)
    if not paths:
        print("no measured profiles (none shipped; give --profiles or set ROAD_ENV_PROFILES)",
              file=sys.stderr)

    print(f"Cars {', '.join(args.cars)} at {', '.join(f'{v:g}' for v in args.speeds)} m/s "
          f"(measured courses of IRI over {COURSE_IRI:g} m/km at "
          f"{', '.join(f'{v:g}' for v in args.course_speeds)} m/s; measured profiles up to "
          f"{args.measured_duration:g} s at the slowest, one stretch at every speed), "
          f"{args.duration:g} s drives at {FS:g} Hz (the joint calibration of a synthetic "
          f"road: one stretch at every speed, {args.stretch:g} s at the slowest); "
          f"errors relative RMS 1-20 Hz, mean over the speeds (worst); ratio errors in % "
          f"(+- the stated one sigma) of the joint blind calibration from all speeds\n")
    print("| road | car | airborne % | true ratios | blind 1 drive | blind all speeds | "
          "noise floor | ms/kt % (all) | mu/kt % (all) | ms/kt % (1 drive, mean) | "
          "fitted w |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    all_reasons: list[str] = []
    t0 = time.perf_counter()
    for index, (kind, (profile_for, _, speeds, duration)) in enumerate(roads.items()):
        for car_name in args.cars:
            measured = kind.startswith("measured:")
            result, reasons = evaluate(kind, profile_for, car_name, speeds, duration,
                                       args.runtime, args.seed + 100 * index,
                                       same_section=measured,
                                       stretch_s=None if measured else args.stretch)
            all_reasons += reasons
            rows, joint = result["rows"], result["joint"]
            if not rows:
                print(f"| {kind} | {car_name} | - | - | - | - | - | - | - | - | - |")
                continue
            j_a = ratio_cell(joint["a_err"], joint["a_std"]) if "a_err" in joint else "-"
            j_b = ratio_cell(joint["b_err"], joint["b_std"]) if "b_err" in joint else "-"
            blind_all = (f"{joint['blind_all']:.3f} ({joint['blind_all_worst']:.3f})"
                         if math.isfinite(joint["blind_all"]) else "-")
            one = [r for r in rows if "a_err" in r]
            one_a = (f"{100 * np.mean([r['a_err'] for r in one]):+.0f} +- "
                     f"{100 * np.mean([r['a_std'] for r in one]):.0f}") if one else "-"
            waviness = ", ".join(f"{r['waviness']:.2f}" for r in one) or "-"
            airborne = 100 * max(r["airborne"] for r in rows)
            print(f"| {kind} | {car_name} | {airborne:.2f} | {cell(rows, 'true')} | "
                  f"{cell(rows, 'blind1')} | {blind_all} | {cell(rows, 'floor')} | {j_a} | "
                  f"{j_b} | {one_a} | {waviness} |", flush=True)
            print(f"  {kind} x {car_name} done, {time.perf_counter() - t0:.0f} s",
                  file=sys.stderr, flush=True)
    print()
    for name, (_, text, speeds, _) in roads.items():
        print(f"- {name} ({', '.join(f'{v:g}' for v in speeds)} m/s): {text}")
    for reason in all_reasons:
        print(f"- refused: {reason}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
