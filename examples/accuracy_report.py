"""Accuracy report: tuned observer gains against the Kalman baseline, past the linear model.

Sweeps one factor at a time about a base scenario (class C, 20 m/s, car parameters off
nominal by up to 10 %, accelerometer noise 0.02 m/s^2 per sample):

* ISO 8608 road class A-E, speed 10-30 m/s, parameter mismatch 0-20 %, noise;
* for three plants behind the data: the linear quarter car, the nonlinear quarter car
  (asymmetric damper, progressive spring, bump stop, tyre lift-off;
  :class:`road_env.plants.NonlinearQuarterCar` defaults) and the half car
  (:data:`road_env.plants.DEFAULT_HALF_CAR`, front axle measured);
* for the sprung accelerometer alone and for both accelerometers;
* for three estimators, all running the nominal thesis quarter car:

  - ``observer``: the recovery observer with gains tuned per scenario and sensor set on
    training drives of the *linear* car (a 5^d grid on the GainBounds unit box, then
    Nelder-Mead from its best point; training seed differs from the test seed): the gains a
    user gets from the linear model, tested on the car that is really there;
  - ``kalman-smoother`` (offline RTS) and ``kalman-filter`` (causal): the Kalman baseline
    (:mod:`road_env.kalman`), road class inferred from the acceleration level, noise level
    the scenario's;
  - both accelerometers only: ``tyre-force`` (:class:`road_env.TyreForceRecovery`, the
    nominal ratios, offline double integration), and the car calibrated blind
    (:func:`road_env.calibration.calibrate`: accelerations and speed, never the road)
    from the scenario's training drives of the plant jointly, never a test drive:
    ``tyre-force-calibrated`` and ``observer-calibrated`` (the tuned gains on the
    calibrated car). Every drive is of another randomised car, so this learns their
    common part (a nonlinear plant's equivalent linear rates), not a test drive's own
    car; if the calibration refuses the drives the nominal car is kept.

Scores, per test drive and then averaged (after 2 s of start-up, before the last 0.5 s,
both roads through the same zero-phase 4th-order 0.5 Hz high-pass): relative RMS error,
correlation, and the relative error of the IRI (ASTM E1926, :mod:`road_env.iri`) of the
recovered road against the true road's.

Writes ``accuracy.md`` (headline and full tables) and PNG plots to ``--out``.

Run: ``PYTHONPATH=$PWD python examples/accuracy_report.py --out out/accuracy`` (about 2
minutes on 2 cores; the README gives times measured) or ``--quick`` (about 15 s of CPU);
``--quiet`` for no progress (a line per scenario and plant, and one at least every 5 s, when
not a terminal).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

if __name__ == "__main__" and not {"--quiet", "--help", "-h"} & set(sys.argv[1:]):
    # At once: the imports below take seconds on a loaded machine.
    print("accuracy: starting (loading numpy, scipy, gymnasium)", file=sys.stderr, flush=True)

import numpy as np
import scipy.optimize

import road_env
from road_env.calibration import CalibrationError, Drive, calibrate
from road_env.iri import iri
from road_env.kalman import KalmanRoadEstimator, road_class_from_accelerations
from road_env.plants import DEFAULT_HALF_CAR, LinearQuarterCar, NonlinearQuarterCar
from road_env.progress import Plan

CAR = road_env.THESIS_CAR
HIGHPASS = road_env.HighPass(cutoff_hz=0.5, order=4)
BASE = {"road_class": "C", "speed": 20.0, "mismatch": 0.10, "noise": 0.02}
FULL_SWEEPS = {"road_class": ["A", "B", "C", "D", "E"], "speed": [10.0, 20.0, 30.0],
               "mismatch": [0.0, 0.10, 0.20], "noise": [0.005, 0.02, 0.05]}
QUICK_SWEEPS = {"road_class": ["C", "E"], "speed": [20.0], "mismatch": [0.10],
                "noise": [0.02]}
ESTIMATORS = ("observer", "kalman-smoother", "kalman-filter", "tyre-force",
              "tyre-force-calibrated", "observer-calibrated")
SENSOR_SETS = ("sprung", "both")
TRANSIENT_S, TAIL_S = 2.0, 0.5


def plants() -> dict[str, road_env.plants.Plant]:
    return {
        "linear": LinearQuarterCar(CAR, "both"),
        "nonlinear": NonlinearQuarterCar(CAR, "both"),  # fixed-step RK4, 0.5 ms
        "half car": DEFAULT_HALF_CAR,
    }


def scenarios(sweeps: dict[str, list]) -> list[dict]:
    """The base scenario and one-factor-at-a-time variations, without duplicates."""
    out: list[dict] = []
    for factor, values in sweeps.items():
        for value in values:
            scenario = {**BASE, factor: value}
            if scenario not in out:
                out.append(scenario)
    return out


def randomisation(scenario: dict) -> road_env.Randomisation:
    return road_env.Randomisation(road_classes=(scenario["road_class"],),
                                  speed_range=(scenario["speed"], scenario["speed"]),
                                  parameter_spread=scenario["mismatch"],
                                  noise_std=scenario["noise"])


def tune_gains(scenario: dict, sensors: str, args: argparse.Namespace) -> np.ndarray:
    """Observer gains tuned on linear-car training drives of the scenario."""
    train = road_env.draw_road_set(np.random.default_rng(args.seed + 1000), args.train_roads,
                                   duration=args.duration, fs=args.fs, sensors=sensors,
                                   randomisation=randomisation(scenario))
    penalty = road_env.TimeDomainPenalty(train, CAR, highpass=HIGHPASS,
                                         transient_s=TRANSIENT_S, tail_s=TAIL_S)
    bounds = road_env.GainBounds(sensors)
    axis = np.linspace(-1.0, 1.0, 5)
    grid = np.array(list(itertools.product(axis, repeat=bounds.dimension)))
    start = grid[np.argmin(penalty.batch(bounds.to_physical(grid)))]

    def objective(unit: np.ndarray) -> float:
        gains = bounds.to_physical(unit)
        return penalty(float(gains[0]), gains[1:])

    result = scipy.optimize.minimize(objective, start, method="Nelder-Mead",
                                     options={"xatol": 1e-3, "fatol": 1e-6,
                                              "maxfev": args.maxfev})
    return bounds.to_physical(result.x)


def scores(estimate: np.ndarray, truth: np.ndarray, fs: float, speeds: np.ndarray) -> dict:
    """Mean relative RMS error, correlation and relative IRI error over drives."""
    window = slice(round(TRANSIENT_S * fs), truth.shape[-1] - round(TAIL_S * fs))
    e = HIGHPASS.zero_phase(estimate, fs)[:, window]
    t = HIGHPASS.zero_phase(truth, fs)[:, window]
    rel_rms = np.sqrt(np.sum((e - t) ** 2, axis=-1) / np.sum(t ** 2, axis=-1))
    corr = np.array([np.corrcoef(a, b)[0, 1] for a, b in zip(e, t, strict=True)])
    iri_true = np.array([iri(row, v / fs).iri for row, v in zip(t, speeds, strict=True)])
    iri_rec = np.array([iri(row, v / fs).iri for row, v in zip(e, speeds, strict=True)])
    return {"rel_rms": float(rel_rms.mean()), "corr": float(corr.mean()),
            "iri_err": float(np.mean(np.abs(iri_rec - iri_true) / iri_true)),
            "iri_true": float(iri_true.mean())}


def evaluate(scenario: dict, plant_name: str, plant, gains: dict[str, np.ndarray],
             args: argparse.Namespace) -> list[dict]:
    spec = randomisation(scenario)
    test = road_env.draw_road_set(np.random.default_rng(args.seed), args.test_roads,
                                  duration=args.duration, fs=args.fs, sensors="both",
                                  randomisation=spec, plant=plant)
    # Calibration data: training drives of this plant (their own seed), never a test drive.
    train = road_env.draw_road_set(np.random.default_rng(args.seed + 2000), args.train_roads,
                                   duration=args.duration, fs=args.fs, sensors="both",
                                   randomisation=spec, plant=plant)
    calibration_drives = [Drive(train.measured[i], args.fs, "both", float(train.speeds[i]),
                                name=f"training drive {i}") for i in range(train.n_roads)]
    rows = []
    for sensors in SENSOR_SETS:
        channels = [0] if sensors == "sprung" else [0, 1]
        measured = test.measured[:, channels]
        model = road_env.quarter_car_model(CAR, sensors)
        g = gains[sensors]
        observer = road_env.RecoveryObserver(model, float(g[0]), g[1:])
        estimates = {"observer": observer.recover(measured, args.fs)}
        smoothed, filtered = [], []
        for i in range(test.n_roads):
            speed = float(test.speeds[i])
            road_class = road_class_from_accelerations(measured[i], args.fs, CAR, sensors,
                                                       speed, scenario["noise"])
            kalman = KalmanRoadEstimator(CAR, sensors, road_class, speed, scenario["noise"],
                                         args.fs)
            smoothed.append(kalman.smooth(measured[i]))
            filtered.append(kalman.filter(measured[i]))
        estimates["kalman-smoother"] = np.array(smoothed)
        estimates["kalman-filter"] = np.array(filtered)
        if sensors == "both":
            estimates.update(calibrated_estimates(measured, calibration_drives, g, args.fs))
        for estimator, estimate in estimates.items():
            rows.append({**scenario, "plant": plant_name, "sensors": sensors,
                         "estimator": estimator,
                         "gains": np.round(g, 3).tolist() if estimator == "observer" else None,
                         **scores(estimate, test.road, args.fs, test.speeds)})
    return rows


def calibrated_estimates(measured: np.ndarray, drives: list[Drive], gains: np.ndarray,
                         fs: float) -> dict[str, np.ndarray]:
    """Tyre-force (nominal, calibrated) and calibrated-observer roads, both accelerometers;
    the car calibrated blind from ``drives`` (training drives) jointly."""
    start = road_env.GainFile.create(CAR, "both", gains[0], gains[1:], fs)
    nominal = (CAR.ms / CAR.kt, CAR.mu / CAR.kt)
    out: dict[str, list] = {"tyre-force": [], "tyre-force-calibrated": [],
                            "observer-calibrated": []}
    try:
        result = calibrate(start, drives)
        ratios, car = (result.spectrum.a, result.spectrum.b), result.gain_file.car
    except CalibrationError:
        ratios, car = nominal, CAR
    for accel in measured:
        for name, pair in (("tyre-force", nominal), ("tyre-force-calibrated", ratios)):
            out[name].append(road_env.TyreForceRecovery(pair, leak=0.0).recover(accel, fs))
        model = road_env.quarter_car_model(car, "both")
        out["observer-calibrated"].append(
            road_env.RecoveryObserver(model, float(gains[0]), gains[1:]).recover(accel, fs))
    return {name: np.array(roads) for name, roads in out.items()}


def markdown(rows: list[dict], args: argparse.Namespace, seconds: float) -> str:
    lines = ["# Accuracy report", "",
             f"{args.test_roads} test drives of {args.duration:g} s at {args.fs:g} Hz per "
             f"scenario and plant (seed {args.seed}); gains tuned on {args.train_roads} "
             f"linear-car drives (seed {args.seed + 1000}); calibrated cars from "
             f"{args.train_roads} training drives of each plant (seed {args.seed + 2000}). "
             f"Nominal model: thesis car. "
             f"Compared after the same zero-phase 0.5 Hz high-pass. Ran in {seconds:.0f} s.",
             "", "## Headline: mean over all scenarios", "",
             "| plant | sensors | estimator | rel. RMS error | correlation | IRI error |",
             "| --- | --- | --- | --- | --- | --- |"]
    for plant, sensors, estimator in itertools.product(
            dict.fromkeys(r["plant"] for r in rows), SENSOR_SETS, ESTIMATORS):
        cell = [r for r in rows if (r["plant"], r["sensors"], r["estimator"])
                == (plant, sensors, estimator)]
        if not cell:  # the tyre-force rows need both accelerometers
            continue
        lines.append(f"| {plant} | {sensors} | {estimator} | "
                     f"{np.mean([r['rel_rms'] for r in cell]):.3f} | "
                     f"{np.mean([r['corr'] for r in cell]):.3f} | "
                     f"{np.mean([r['iri_err'] for r in cell]):.3f} |")
    lines += ["", "## All scenarios", "",
              "| class | speed m/s | mismatch | noise m/s² | plant | sensors | estimator | "
              "rel. RMS | corr. | IRI true m/km | IRI error | gains G, H |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['road_class']} | {r['speed']:g} | {r['mismatch']:.0%} | "
                     f"{r['noise']:g} | {r['plant']} | {r['sensors']} | {r['estimator']} | "
                     f"{r['rel_rms']:.3f} | {r['corr']:.3f} | {r['iri_true']:.2f} | "
                     f"{r['iri_err']:.3f} | {r['gains'] or ''} |")
    return "\n".join(lines) + "\n"


#: Axis labels of the swept factors, with units, and how their values read.
FACTOR_LABELS = {"road_class": "ISO 8608 road class", "speed": "speed, m/s",
                 "mismatch": "car parameter mismatch, %",
                 "noise": "accelerometer noise, m/s² RMS"}
FACTOR_TICKS = {"mismatch": lambda v: f"{100 * v:g}", "noise": lambda v: f"{v:g}",
                "speed": lambda v: f"{v:g}", "road_class": str}
SENSOR_LABELS = {"sprung": "sprung accelerometer", "both": "both accelerometers"}
#: Metrics plotted, their labels, and the factor that turns them into the plotted unit.
METRICS = (("rel_rms", "relative RMS error, %", 100.0), ("corr", "correlation", 1.0),
           ("iri_err", "relative IRI error, %", 100.0))


def plot(rows: list[dict], sweeps: dict[str, list], out: Path,
         plan: Plan | None = None) -> list[Path]:
    """One figure per metric: a row of panels per plant, a column per swept factor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    plan = plan or Plan(quiet=True)
    for metric, label, scale in METRICS:
        with plan.stage("figure", f"figure: {metric}.png"):
            written.append(_plot_metric(plt, rows, sweeps, out, metric, label, scale))
    return written


def _plot_metric(plt, rows: list[dict], sweeps: dict[str, list], out: Path, metric: str,
                 label: str, scale: float) -> Path:
    plant_names = list(dict.fromkeys(r["plant"] for r in rows))
    colours = dict(zip(ESTIMATORS, ("tab:blue", "tab:orange", "tab:green", "tab:red",
                                    "tab:purple", "tab:brown"), strict=True))
    styles = {"sprung": "--", "both": "-"}
    fig, axes = plt.subplots(len(plant_names), len(sweeps), squeeze=False,
                             figsize=(2.9 * len(sweeps) + 2.4, 2.5 * len(plant_names)
                                      + 0.8),
                             sharey="row", layout="constrained")
    for i, plant in enumerate(plant_names):
        for j, (factor, values) in enumerate(sweeps.items()):
            ax = axes[i, j]
            for estimator, sensors in itertools.product(ESTIMATORS, SENSOR_SETS):
                ys = []
                for value in values:
                    scenario = {**BASE, factor: value}
                    match = [r[metric] for r in rows if r["plant"] == plant
                             and r["sensors"] == sensors and r["estimator"] == estimator
                             and all(r[k] == v for k, v in scenario.items())]
                    ys.append(scale * match[0] if match else np.nan)
                if np.all(np.isnan(ys)):  # an estimator this sensor set lacks
                    continue
                ax.plot(range(len(values)), ys, styles[sensors], marker="o",
                        color=colours[estimator],
                        label=f"{estimator}, {SENSOR_LABELS[sensors]}")
            ax.set_xticks(range(len(values)), [FACTOR_TICKS[factor](v) for v in values])
            ax.set_xlim(-0.3, len(values) - 0.7)
            if i == len(plant_names) - 1:
                ax.set_xlabel(FACTOR_LABELS[factor])
            if i == 0:
                ax.set_title(f"varying {FACTOR_LABELS[factor].split(',')[0]}", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{plant} plant\n{label}")
            ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=8,
               frameon=False)
    base = (f"class {BASE['road_class']}, {BASE['speed']:g} m/s, mismatch "
            f"{BASE['mismatch']:.0%}, noise {BASE['noise']:g} m/s²")
    fig.suptitle(f"{label.split(',')[0][0].upper() + label.split(',')[0][1:]} of the "
                 f"recovered road, one factor varied at a time\nabout the base scenario "
                 f"({base}); line: both accelerometers, dashed: the sprung one alone",
                 fontsize=10)
    path = out / f"{metric}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/accuracy"),
                        help="output directory (default out/accuracy)")
    parser.add_argument("--quick", action="store_true", help="a small sweep, about 15 s of CPU")
    parser.add_argument("--seed", type=int, default=1, help="test-drive seed (default 1)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress and no headline on the terminal")
    args = parser.parse_args()
    if args.quick:
        # 12 s: the blind calibration needs 10 s of driving.
        sweeps, args.fs, args.duration = QUICK_SWEEPS, 200.0, 12.0
        args.test_roads, args.train_roads, args.maxfev = 2, 2, 40
    else:
        sweeps, args.fs, args.duration = FULL_SWEEPS, 250.0, 20.0
        args.test_roads, args.train_roads, args.maxfev = 8, 4, 120
    args.out.mkdir(parents=True, exist_ok=True)
    cases = scenarios(sweeps)
    the_plants = plants()
    # Seconds per stage, measured with --quick on 2 cores under a load of 6 and scaled by
    # the samples each one runs; the first stage of each kind corrects its kind.
    tune_s = 1.2e-5 * args.train_roads * args.duration * args.fs * args.maxfev
    # The test drives and the plant's training drives (the calibration's data).
    test_samples = (args.test_roads + args.train_roads) * args.duration * args.fs
    evaluate_s = {"linear": 1.4e-3, "nonlinear": 1.6e-3, "half car": 1.0e-3}
    stages = [stage for _ in cases for stage in
              [("tune", tune_s), *((f"evaluate {name}", test_samples * evaluate_s[name])
                                   for name in the_plants)]]
    stages += [("figure", 4.0)] * len(METRICS)
    start = time.perf_counter()
    rows: list[dict] = []
    with Plan(stages, label="accuracy", quiet=args.quiet) as plan:
        for k, scenario in enumerate(cases, 1):
            where = (f"scenario {k}/{len(cases)} (class {scenario['road_class']}, "
                     f"{scenario['speed']:g} m/s, mismatch {scenario['mismatch']:.0%}, "
                     f"noise {scenario['noise']:g} m/s²)")
            with plan.stage("tune", f"{where}: tuning the gains"):
                gains = {s: tune_gains(scenario, s, args) for s in SENSOR_SETS}
            for name, plant in the_plants.items():
                with plan.stage(f"evaluate {name}", f"{where}: {name} plant") as stage:
                    new = evaluate(scenario, name, plant, gains, args)
                    rows.extend(new)
                    best = min(new, key=lambda r: r["rel_rms"])
                    stage.done(f"{where}: {name} plant, best {best['estimator']} "
                               f"({best['sensors']}) relative RMS error "
                               f"{best['rel_rms']:.3f}")
        seconds = time.perf_counter() - start
        report = markdown(rows, args, seconds)
        (args.out / "accuracy.md").write_text(report)
        written = plot(rows, sweeps, args.out, plan)
    if not args.quiet:
        headline = report.split("## All scenarios")[0]
        print(headline)
        print(f"wrote {args.out / 'accuracy.md'} and {', '.join(str(p) for p in written)}")


if __name__ == "__main__":
    main()
