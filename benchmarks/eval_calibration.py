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

With ``--sprung-reference`` it evaluates instead the body-sensor reference path of issue 19:
a sprung-only observer START (the default ``compare --export``, given as ``--start``; else
the thesis car at G 347 1/s, H 1287, that export's gains), calibrated with a surveyed
profile from one 36 s drive at 15 m/s (output-error identification, gains re-tuned), then
the runtime on four other drives of the same car: two further stand-in measured roads (a
bent spectrum, flat equivalent Gd 35e-6 m^3 to 0.4 cycles/m then five-fold down by
1.6 cycles/m, IRI about 3 m/km) at 10 and 25 m/s, a jointed concrete road (slabs 4-6 m,
curl, faulting) at 20 m/s, ISO B at 12 m/s and rough ISO D at 25 m/s (issue 19's case
that no linear recovery reaches). The calibrated file is an observer's or, where the
identified damper asymmetry is significant and it wins the calibration's validation, the
switched fixed-lag smoother's (:mod:`road_env.switched`); the rows below it say which.
Cars: the near one above and a stand-in of the issue's real car's identified quarter car
(ks three times the thesis car's per unit mass, kt 8 % lower and mu 13 % higher per unit
mass than issue 19's identified figures
give, nonlinear with the default asymmetry, cubic spring, bump stop, lift-off), noise
0.05 m/s^2.

Run:  PYTHONPATH=$PWD python benchmarks/eval_calibration.py [--start GAINS.json]
          [--observer-reference]
      PYTHONPATH=$PWD python benchmarks/eval_calibration.py --sprung-reference
          [--start DEFAULT_EXPORT.json]
      PYTHONPATH=$PWD python benchmarks/eval_calibration.py --blind-speeds

``--blind-speeds``: blind tyre-force calibration (both accelerometers) on one stand-in
measured road (bent spectrum, random Fourier amplitudes), from one drive at 15 m/s (the
power-law prior fails: refused) and from three drives of it at 8, 15 and 25 m/s (the speed
criterion): 36 s each (288, 540 and 900 m of the road: different stretches of it), and
over the same 288 m at each speed; then the runtime on another road of that spectrum at
12 and 20 m/s.
"""

from __future__ import annotations

import argparse
import math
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


def run_runtime(gain_file: GainFile, measured: np.ndarray, speed: float | None = None
                ) -> np.ndarray:
    recoverer = StreamingRecoverer(gain_file)
    columns = [0, 1] if gain_file.sensors == "both" else [0]
    t = np.arange(measured.shape[-1]) / gain_file.sample_rate_hz
    speeds = None if speed is None else np.full(t.shape, float(speed))
    rows = np.concatenate([recoverer.push(measured[columns].T, t, speeds),
                           recoverer.finish()])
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


#: Stand-in of issue 19's real car: ks/ms 128, kt/ms 321, mu/ms 0.130.
REAL_CAR = QuarterCar(ms=430.0, mu=56.0, ks=55000.0, cs=1800.0, kt=138000.0)


def bent_profile(rng: np.random.Generator, length: float, spacing: float) -> np.ndarray:
    """A stand-in measured road: ISO-like (w = 2, equivalent Gd 35e-6 m^3) up to
    0.4 cycles/m, then 1.16 steeper (five-fold down by 1.6 cycles/m); random phases."""
    n = round(length / spacing) + 1
    freqs = np.fft.rfftfreq(n, spacing)
    band = (freqs >= 0.01) & (freqs <= min(10.0, 0.5 / spacing))
    psd = np.zeros_like(freqs)
    f = freqs[band]
    psd[band] = 35e-6 * (f / 0.1) ** -2 * np.where(f > 0.4, (f / 0.4) ** -1.16, 1.0)
    amplitude = np.sqrt(2.0 * psd * freqs[1]) * np.exp(2j * np.pi * rng.random(freqs.size))
    z = np.fft.irfft(amplitude * n / 2.0, n)
    return z - z[0]


def jointed_profile(rng: np.random.Generator, length: float, spacing: float) -> np.ndarray:
    """Jointed concrete: slabs 4-6 m, each curled up 1-2 mm at its ends, faulting steps of
    up to 3 mm at the joints, on a smooth ISO A background."""
    from road_env.roads import iso8608_profile

    x = np.arange(round(length / spacing) + 1) * spacing
    z = iso8608_profile(rng, "A", length=x[-1], spacing=spacing).elevation[:x.size]
    joints = np.cumsum(rng.uniform(4.0, 6.0, size=int(length / 4.0) + 2))
    slab = np.searchsorted(joints, x)
    starts = np.concatenate([[0.0], joints])[slab]
    ends = joints[slab]
    u = (x - starts) / (ends - starts) * 2.0 - 1.0
    curl = rng.uniform(1e-3, 2e-3, size=joints.size + 1)[slab] * u ** 2
    fault = np.cumsum(rng.uniform(-3e-3, 3e-3, size=joints.size + 1))[slab]
    out = z + curl + fault
    return out - out[0]


def section_drive(plant, kind: str, seed: int, speed: float, duration: float = 36.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(road, measured)`` of one drive at ``speed`` over a road of ``kind``."""
    rng = np.random.default_rng(seed)
    spacing = speed / FS
    length = speed * duration + 2 * spacing
    if kind == "measured":
        road = bent_profile(rng, length, spacing)
    elif kind == "jointed":
        road = jointed_profile(rng, length, spacing)
    else:
        from road_env.roads import iso8608_profile

        road = iso8608_profile(rng, kind, length=length, spacing=spacing,
                               band=(0.01, min(10.0, 0.5 / spacing))).elevation
    road = road[:round(duration * FS)]
    accel = plant.measure(road, FS)
    return road, accel + NOISE * rng.standard_normal(accel.shape)


def one_road_at_speeds(plant, seed: int, speeds: tuple[float, ...], duration: float = 36.0,
                       random_amplitudes: bool = True, same_section: bool = False):
    """One stand-in measured road (bent spectrum, random amplitudes) driven at each speed:
    ``[(road, measured, speed), ...]``; ``duration`` s each, or with ``same_section`` the
    same stretch of road at every speed (``duration`` s at the slowest)."""
    rng = np.random.default_rng(seed)
    spacing = 0.02
    n = 1 << 16
    freqs = np.fft.rfftfreq(n, spacing)
    psd = np.zeros_like(freqs)
    inside = (freqs >= 0.01) & (freqs <= 10.0)
    f = freqs[inside]
    psd[inside] = 35e-6 * (f / 0.1) ** -2 * np.where(f > 0.4, (f / 0.4) ** -1.16, 1.0)
    scatter = (rng.standard_normal(freqs.size) + 1j * rng.standard_normal(freqs.size)) \
        if random_amplitudes else math.sqrt(2.0) * np.exp(2j * np.pi * rng.random(freqs.size))
    profile = np.fft.irfft(np.sqrt(psd * freqs[1]) * scatter * n / 2.0, n)
    x = np.arange(n) * spacing
    out = []
    for speed in speeds:
        seconds = duration * min(speeds) / speed if same_section else duration
        t = np.arange(round(seconds * FS)) / FS
        road = np.interp(speed * t, x, profile)
        road -= road[0]
        accel = plant.measure(road, FS)
        out.append((road, accel + NOISE * rng.standard_normal(accel.shape), speed))
    return out


def blind_speeds() -> None:
    """Blind tyre-force calibration on a road that is not one power law: refused from one
    speed, from three speeds by the speed criterion; the runtime on the other drives."""
    from road_env.calibration import UnreliableCalibration
    from road_env.plants import NonlinearQuarterCar

    start = GainFile.create_tyre_force(THESIS_CAR, FS)
    print("| car | calibration drives | outcome | ms/kt error (stated) | mu/kt error (stated) "
          "| test drive | rel. RMS 1-20 Hz | correlation | IRI error per 100 m |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for car_name, car in (("near (8-10 % off)", CARS["near (8-10 % off)"]),
                          ("far (25-55 % off)", CARS["far (25-55 % off)"]),
                          ("real car stand-in (ks x3)", REAL_CAR)):
        plant = NonlinearQuarterCar(car=car, sensors="both")
        speeds = (8.0, 15.0, 25.0)
        runs = one_road_at_speeds(plant, 1, speeds)
        same = one_road_at_speeds(plant, 1, speeds, same_section=True)
        tests = one_road_at_speeds(plant, 2, (12.0, 20.0))
        drives = [Drive(m, FS, "both", v, name=f"{v:g} m/s") for _, m, v in runs]
        section = [Drive(m, FS, "both", v, name=f"{v:g} m/s") for _, m, v in same]
        for label, chosen in (("one, 15 m/s", drives[1:2]),
                              ("three, 8/15/25 m/s, 36 s each", drives),
                              (f"three, 8/15/25 m/s, the same {36 * speeds[0]:g} m", section)):
            try:
                result = calibrate(start, chosen)
            except UnreliableCalibration as error:
                print(f"| {car_name} | {label} | refused (exit 3): "
                      f"{str(error).split(':')[1].split('(')[0].strip()[:60]}... | - | - | - | "
                      f"- | - | - |")
                continue
            a, b = result.gain_file.tyre_force.ratios
            (_, sa), (_, sb) = result.parameters["ms/kt"], result.parameters["mu/kt"]
            ta, tb = car.ms / car.kt, car.mu / car.kt - 1.0 / (12.0 * FS * FS)
            how = "speed criterion" if "speed criterion" in result.extra else "power law"
            for road, measured, speed in tests:
                rel, corr, iri_error = scores(run_runtime(result.gain_file, measured), road,
                                              speed)
                print(f"| {car_name} | {label} | {how} | {100 * (a / ta - 1):+.1f} % "
                      f"({100 * sa / a:.1f} %) | {100 * (b / tb - 1):+.1f} % "
                      f"({100 * sb / b:.1f} %) | another such road at {speed:g} m/s | {rel:.4f} | "
                      f"{corr:.5f} | {100 * iri_error:.2f} % |", flush=True)


def sprung_reference(start: GainFile, retune_budget: int) -> None:
    """The body-sensor reference path (see the module docstring)."""
    from road_env.plants import NonlinearQuarterCar

    tests = (("measured", 2, 10.0), ("measured", 3, 25.0), ("jointed", 4, 20.0),
             ("B", 5, 12.0), ("D", 6, 25.0))
    print("| car | gain file | test drive | rel. RMS 1-20 Hz | correlation | IRI error per "
          "100 m | calibrate s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for car_name, car in (("near (8-10 % off)", CARS["near (8-10 % off)"]),
                          ("real car stand-in (ks x3)", REAL_CAR)):
        plant = NonlinearQuarterCar(car=car, sensors="both")
        road, accel = section_drive(plant, "measured", 1, 15.0)
        drive = Drive(accel[:1], FS, "sprung", 15.0, road, name="section.csv")
        t0 = time.perf_counter()
        result = calibrate(start, [drive], retune_budget=retune_budget)
        spent = time.perf_counter() - t0
        for label, gain_file in (("START", start), ("calibrated", result.gain_file)):
            rows = []
            for kind, seed, speed in tests:
                test_road, test_accel = section_drive(plant, kind, seed, speed)
                recovered = run_runtime(gain_file, test_accel, speed)
                rows.append(scores(recovered, test_road, speed))
                rel, corr, iri_error = rows[-1]
                name = {"measured": "stand-in measured", "jointed": "jointed concrete"}.get(
                    kind, f"ISO {kind}")
                print(f"| {car_name} | {label} | {name} at {speed:g} m/s | {rel:.3f} | "
                      f"{corr:.4f} | {100 * iri_error:.1f} % | "
                      f"{f'{spent:.1f}' if label == 'calibrated' else '-'} |", flush=True)
        found = ", ".join(f"{k} {v:.4g} +- {s:.2g}" for k, (v, s) in result.parameters.items())
        truth = (f"ks/ms {car.ks / car.ms:.4g}, cs/ms {car.cs / car.ms:.4g}, kt/ms "
                 f"{car.kt / car.ms:.4g}, mu/ms {car.mu / car.ms:.4g}, rebound/compression 3, "
                 f"cubic 100, bump-stop gap 0.06, rate 10")
        print(f"|  | identified: {found} |  |  |  |  |  |")
        print(f"|  | true: {truth} |  |  |  |  |  |")
        calibrated = result.gain_file
        if calibrated.method == "kalman":
            corner, level, noise, lag = calibrated.kalman.parameters
            recovery = (f"switched smoother: corner {corner:.4g} Hz, level {level:.3g} m^2/s, "
                        f"noise {noise:.3g} m/s^2, lag {lag:g} s, rebound/compression "
                        f"{calibrated.kalman.rebound_compression:.4g}")
        else:
            recovery = f"observer: G {calibrated.G:.4g}, H {list(calibrated.H)}"
        print(f"|  | {recovery} (START G {start.G:.4g}, H {list(start.H)}) |  |  |  |  |  |")
        if "validation" in result.extra:
            print(f"|  | validation: {result.extra['validation']} |  |  |  |  |  |")
        print(flush=True)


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
    parser.add_argument("--sprung-reference", action="store_true",
                        help="the body-sensor reference path of issue 19 instead")
    parser.add_argument("--blind-speeds", action="store_true",
                        help="blind tyre-force calibration on a bent-spectrum road, from one "
                             "speed and from three")
    parser.add_argument("--retune-budget", type=int, default=150,
                        help="evaluations of the gains' re-tuning (--sprung-reference)")
    args = parser.parse_args()
    given = read_gain_file(args.start) if args.start else None
    if args.blind_speeds:
        blind_speeds()
        return
    if args.sprung_reference:
        FS = given.sample_rate_hz if given else FS
        start = given or GainFile.create(THESIS_CAR, "sprung", 347.0, [1287.0], FS)
        sprung_reference(start, args.retune_budget)
        return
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
