"""Where the tyre-force recovery is wrong, and how it compares with the observer.

Table 1 moves one thing at a time away from the recovery's assumptions (the tyre on the
road, ``kt (zr - zu) = ms zs'' + mu zu''`` per corner, exact accelerometers), on drives of a
true car with *known* ratios (no parameter spread, so "true ratios" are exact):

* the floor: noise-free linear data, exact double integration (``leak = 0``): only the
  first-order-hold integration of the sampled unsprung acceleration is left;
* the default leak; accelerometer noise; ratios 10 % off;
* the nonlinear quarter car (asymmetric damper, progressive spring, bump stop) with an
  ideal tyre, then with tyre lift-off, on rough roads where the wheel leaves the ground;
* the half car: pitch-decoupled (dynamic index 1, each axle a quarter car with sprung mass
  ``m b / L``) and with the default dynamic index 0.9 (pitch coupling), with the front
  corner's ratios and with the thesis car's.

Table 2: the tyre-force recovery with the nominal ratios, and tuned, against the observer
tuned for the plant that is there (CMA-ES on the same training drives, both
accelerometers), on the same held-out drives of the comparison's default randomisation
(classes A-D, 5-30 m/s, parameters +-10 %, noise 0.02 m/s^2), for each plant.

Scores after the same zero-phase 0.5 Hz high-pass, between 2 s and the last 0.5 s: relative
RMS error (%) and the relative error of the IRI (%), means over drives.

Run: ``PYTHONPATH=$PWD python examples/tyre_force_accuracy.py`` (about 7 s on 2 cores) or
``--quick`` (a smoke test).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

import road_env
from optimizers import registry
from optimizers.base import Problem
from optimizers.problem import ProblemSettings
from optimizers.reference import iri_per_drive
from road_env.plants import DEFAULT_HALF_CAR, NonlinearQuarterCar
from road_env.tyre_force import DEFAULT_LEAK, TyreForceRecovery

CAR = road_env.THESIS_CAR
HIGHPASS = road_env.HighPass(0.5, 4)
FS = 500.0


def drives(rng_seed: int, n: int, duration: float, road_class: str, speed: float,
           noise: float = 0.0, plant=None) -> road_env.RoadSet:
    spec = road_env.Randomisation(road_classes=(road_class,), speed_range=(speed, speed),
                                  parameter_spread=0.0, noise_std=noise)
    return road_env.draw_road_set(np.random.default_rng(rng_seed), n, duration=duration,
                                  fs=FS, randomisation=spec, plant=plant)


def scores(recovered: np.ndarray, road_set: road_env.RoadSet) -> tuple[float, float]:
    """Mean relative RMS error (%) and mean IRI error (%) after the high-pass."""
    window = slice(round(2.0 * FS), road_set.n_samples - round(0.5 * FS))
    true = HIGHPASS.zero_phase(road_set.road, FS)[:, window]
    estimate = HIGHPASS.zero_phase(recovered, FS)[:, window]
    rms = np.sqrt(np.sum((estimate - true) ** 2, -1) / np.sum(true ** 2, -1))
    iri_true = iri_per_drive(true, road_set.speeds, FS)
    iri_estimate = iri_per_drive(estimate, road_set.speeds, FS)
    return 100 * float(rms.mean()), 100 * float(np.mean(np.abs(iri_estimate - iri_true)
                                                         / iri_true))


def where_wrong(args: argparse.Namespace) -> list[tuple[str, float, float, str]]:
    n, duration = args.drives, args.duration
    rows = []

    def row(case: str, recovery: TyreForceRecovery, road_set, note: str = "") -> None:
        rms, iri_error = scores(recovery.recover(road_set.measured, FS), road_set)
        rows.append((case, rms, iri_error, note))
        print(f"  {case}: {rms:.3f} %", flush=True)

    exact = TyreForceRecovery.from_car(CAR, leak=0.0)
    nominal = TyreForceRecovery.from_car(CAR)
    clean = drives(1, n, duration, "C", 20.0)
    row("linear, no noise, leak 0 (the floor)", exact, clean, "FOH integration, ~dt^2")
    row(f"linear, no noise, default leak {DEFAULT_LEAK:g} 1/s", nominal, clean)
    row("linear, no noise, leak 0.01 1/s", TyreForceRecovery.from_car(CAR, 0.01), clean)
    for noise in (0.02, 0.05, 0.1):
        row(f"linear, noise {noise:g} m/s^2", nominal, drives(1, n, duration, "C", 20.0, noise))
    row("linear, ms/kt 10 % high", TyreForceRecovery((1.1 * nominal.a, nominal.b)), clean,
        "body-mode bump")
    row("linear, mu/kt 10 % high", TyreForceRecovery((nominal.a, 1.1 * nominal.b)), clean,
        "wheel-hop peak")
    n_rough = max(1, n // 2)
    for lift_off in (False, True):
        plant = NonlinearQuarterCar(CAR, "both", tyre_lift_off=lift_off)
        for road_class in ("D", "E"):
            roads = drives(2, n_rough, duration, road_class, 25.0)  # the roads, linear car
            responses = [plant.simulate(road, FS) for road in roads.road]
            road_set = replace(roads, measured=np.stack([r.accelerations for r in responses]))
            airborne = np.mean([r.airborne.mean() for r in responses])
            tyre = "tyre lift-off" if lift_off else "ideal tyre"
            row(f"nonlinear, {tyre}, class {road_class} 25 m/s", nominal, road_set,
                (f"tyre off the road {100 * airborne:.2f} % of the time" if lift_off else
                 f"contact force would be negative {100 * airborne:.2f} % of the time"))
    for index in (1.0, 0.9):
        half = replace(DEFAULT_HALF_CAR, sensors="both", pitch_inertia=index
                       * DEFAULT_HALF_CAR.body_mass * DEFAULT_HALF_CAR.a * DEFAULT_HALF_CAR.b)
        road_set = drives(3, n, duration, "C", 20.0, plant=half)
        row(f"half car, dynamic index {index:g}, front corner's ratios",
            TyreForceRecovery.from_car(half.car), road_set, "ms = m b / L")
        row(f"half car, dynamic index {index:g}, thesis car's ratios", nominal, road_set)
    return rows


def against_observer(args: argparse.Namespace) -> list[tuple[str, str, float, float]]:
    rows = []
    for plant in ("linear", "nonlinear", "half-car"):
        settings = ProblemSettings(sensors="both", plant=plant, n_roads=args.train,
                                   n_test_roads=args.test, duration=args.duration, fs=FS)
        started = time.perf_counter()
        train, test = settings.training_roads(), settings.test_roads()  # drawn once
        observer_penalty = road_env.TimeDomainPenalty(train, CAR)
        tyre_penalty = road_env.TyreForcePenalty(train, CAR)
        tuned = {}
        for method, bounds, penalty in (
                ("observer", settings.bounds, observer_penalty),
                ("tyre-force", settings.with_(method="tyre-force").bounds, tyre_penalty)):
            problem = Problem(bounds, penalty.batch, name=f"{plant} {method}")
            tuned[method] = registry.create("cmaes").optimize(problem, args.budget,
                                                              seed=0).gains
        candidates = {
            f"observer, tuned (cmaes, {args.budget} evals)":
                road_env.RecoveryObserver(road_env.quarter_car_model(CAR, "both"),
                                          tuned["observer"][0], tuned["observer"][1:]),
            "tyre-force, nominal ratios": TyreForceRecovery.from_car(CAR),
            f"tyre-force, tuned (cmaes, {args.budget} evals)":
                TyreForceRecovery.from_parameters(tuned["tyre-force"]),
        }
        for name, recovery in candidates.items():
            rms, iri_error = scores(recovery.recover(test.measured, FS), test)
            rows.append((plant, name, rms, iri_error))
            print(f"  {plant} {name}: {rms:.2f} % ({time.perf_counter() - started:.0f} s)",
                  flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test")
    args = parser.parse_args()
    sizes = ((2, 6.0, 2, 2, 20) if args.quick else (8, 20.0, 8, 8, 150))
    args.drives, args.duration, args.train, args.test, args.budget = sizes
    print("Table 1: where the tyre-force recovery is wrong", flush=True)
    table1 = where_wrong(args)
    print("Table 2: against the observer", flush=True)
    table2 = against_observer(args)
    print(f"\nTable 1 ({args.drives} drives x {args.duration:g} s at {FS:g} Hz, both "
          f"accelerometers, true car = nominal (no spread); rough roads: "
          f"{max(1, args.drives // 2)} drives)\n")
    print("| case | rel. RMS error % | IRI error % | note |\n| --- | --- | --- | --- |")
    for case, rms, iri_error, note in table1:
        print(f"| {case} | {rms:.3f} | {iri_error:.2f} | {note} |")
    print(f"\nTable 2 ({args.train} training / {args.test} held-out drives x "
          f"{args.duration:g} s at {FS:g} Hz, both accelerometers)\n")
    print("| plant | recovery | rel. RMS error % | IRI error % |\n| --- | --- | --- | --- |")
    for plant, name, rms, iri_error in table2:
        print(f"| {plant} | {name} | {rms:.2f} | {iri_error:.2f} |")


if __name__ == "__main__":
    main()
