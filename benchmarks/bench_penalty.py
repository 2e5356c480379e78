"""Time one time-domain penalty evaluation: fast path against python-control.

One evaluation: 8 roads of 25,000 samples each (50 s at 500 Hz), both accelerometers.

* fast path: :meth:`road_env.TimeDomainPenalty.evaluate` with its default backend, the
  compiled recursion (``road_env/_recursion.c``) where it was built;
* numpy path: the same with ``backend="numpy"`` (block recursions on BLAS), the fallback
  where no C compiler was at hand;
* baseline (named ``forced_response``): the same penalty with the recovered roads from
  ``control.forced_response`` of the combined observer model, one call per road, and the
  same zero-phase high-pass (``scipy.signal.sosfiltfilt(..., padtype=None)``).

All are timed in the same run, in alternating rounds (so that a change of load on the
shared machine hits them alike), each with BLAS on one thread, the best time of each kept.
The script prints the ratios against the baseline and the largest differences: of the
high-passed error signal each fast path scores (``hp(recovered) - hp(true)``), relative to
the peak of the baseline's high-passed recovered road; of the raw recovered road
(:meth:`TimeDomainPenalty.recover`), relative to the baseline's peak; and of the penalty.
Target: ratio >= 300, differences <= 1e-9 of the peak.

Run: ``python benchmarks/bench_penalty.py [--rounds N] [--repeats N]``.
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np

import road_env
from road_env.lti import single_threaded_blas
from road_env.penalties import TimeDomainPenalty

GAINS = [(1.0, [10.0, 0.1]), (2.0, [1.0, 0.01]), (0.5, [0.0, 20.0])]


def baseline_penalty(penalty: TimeDomainPenalty, G: float, H: list[float]
                     ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """The penalty computed the plain way, with ``control.forced_response``.

    Returns the penalty, the recovered roads, their zero-phase high-pass and the error
    signal ``hp(recovered) - hp(true)``.
    """
    road_set = penalty.road_set
    system = penalty.observer(G, H).to_control()
    time_s = road_set.time
    recovered = np.stack([control.forced_response(system, time_s, measured,
                                                  squeeze=False).outputs[0]
                          for measured in road_set.measured])
    highpass = penalty.highpass
    recovered_hp = highpass.zero_phase(recovered, road_set.fs)
    error = recovered_hp - highpass.zero_phase(road_set.road, road_set.fs)
    window = error[:, penalty.window]
    per_road = np.sum(window ** 2, axis=-1) / penalty.true_power
    return float(np.mean(per_road)), recovered, recovered_hp, error


def best_time(function, repeats: int) -> float:
    best = np.inf
    with single_threaded_blas():
        for _ in range(repeats):
            start = time.perf_counter()
            function()
            best = min(best, time.perf_counter() - start)
    return best


def alternating_best(functions: dict, rounds: int, repeats: dict) -> dict:
    """Best time of each function, measured round by round in turn."""
    best = dict.fromkeys(functions, np.inf)
    for _ in range(rounds):
        for name, function in functions.items():
            best[name] = min(best[name], best_time(function, repeats[name]))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3,
                        help="alternating rounds (one baseline run and --repeats runs of "
                             "each fast path each; default 3)")
    parser.add_argument("--repeats", type=int, default=10,
                        help="fast-path runs per round (default 10)")
    args = parser.parse_args()

    road_set = road_env.draw_road_set(np.random.default_rng(2024), 8, duration=50.0,
                                      fs=500.0, sensors="both")
    fast = TimeDomainPenalty(road_set, road_env.THESIS_CAR)
    numpy_path = TimeDomainPenalty(road_set, road_env.THESIS_CAR, backend="numpy")
    paths = {fast.backend: fast} if fast.backend == "numpy" else {fast.backend: fast,
                                                                  "numpy": numpy_path}
    print(f"penalty evaluation: {road_set.n_roads} roads x {road_set.n_samples} samples, "
          f"sensors={road_set.sensors}, fs={road_set.fs:g} Hz; fast path: {fast.backend}")
    print(f"{'G':>5} {'H':>12} {'path':>9} {'ms':>8} {'baseline ms':>12} {'ratio':>6} "
          f"{'error diff/peak':>16} {'road diff/peak':>15} {'penalty rel diff':>17}")
    ratios: dict[str, list[float]] = {name: [] for name in paths}
    for G, H in GAINS:
        functions = {name: (lambda p=p, G=G, H=H: p.evaluate(G, H)) for name, p in paths.items()}
        functions["baseline"] = lambda G=G, H=H: baseline_penalty(fast, G, H)
        repeats = {name: args.repeats for name in paths} | {"baseline": 1}
        best = alternating_best(functions, args.rounds, repeats)
        reference_penalty, reference, reference_hp, reference_error = baseline_penalty(
            fast, G, H)
        hp_peak = np.max(np.abs(reference_hp))
        road_diff = np.max(np.abs(fast.recover(G, H) - reference)) / np.max(np.abs(reference))
        for name, p in paths.items():
            error_diff = np.max(np.abs(p.error(G, H) - reference_error)) / hp_peak
            penalty_diff = abs(p.evaluate(G, H).penalty - reference_penalty) / reference_penalty
            ratio = best["baseline"] / best[name]
            ratios[name].append(ratio)
            print(f"{G:5.2g} {H!s:>12} {name:>9} {best[name] * 1e3:8.2f} "
                  f"{best['baseline'] * 1e3:12.1f} {ratio:6.0f} {error_diff:16.2e} "
                  f"{road_diff:15.2e} {penalty_diff:17.2e}")
    for name, values in ratios.items():
        print(f"{name} against forced_response: min {min(values):.0f}x, "
              f"median {np.median(values):.0f}x (target >= 300x)")


if __name__ == "__main__":
    main()
