"""Time the tyre-force penalty's batch against the direct recovery and the observer's.

The training problem of the comparison's default size: 16 drives x 20 s at 500 Hz, both
accelerometers. Populations of 32 candidates, timed per candidate:

* ``tyre-force, new leaks``: :meth:`road_env.TyreForcePenalty.batch`, every candidate a
  leak rate never seen (the worst case: one integrator run and one high-pass each);
* ``tyre-force, one leak``: the same population with one leak rate (only the quadratic
  forms: what an optimiser of ``a`` and ``b`` alone pays);
* ``direct`` (named baseline): :meth:`road_env.TyreForceRecovery.recover` of every drive,
  ``HighPass.zero_phase`` (``sosfiltfilt``) of it and the squared error, per candidate;
* ``observer``: :meth:`road_env.TimeDomainPenalty.batch` on the same drives, for scale.

All are timed in the same run, in alternating rounds, BLAS on one thread, the best round
of each kept; the script prints the ratios against the direct baseline and the largest
relative difference of the penalties from it. Target: ratio >= 5 for new leaks.

Run: ``python benchmarks/bench_tyre_force_penalty.py [--rounds N]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import road_env
from road_env.lti import single_threaded_blas

CANDIDATES = 32


def direct(penalty: road_env.TyreForcePenalty, parameters: np.ndarray) -> np.ndarray:
    out = np.empty(len(parameters))
    for i, row in enumerate(parameters):
        error = penalty.error(row)[:, penalty.window]
        out[i] = np.mean(np.sum(error ** 2, axis=1) / penalty.true_power)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    drives = road_env.draw_road_set(np.random.default_rng(0), 16, duration=20.0, fs=500.0)
    tyre = road_env.TyreForcePenalty(drives, road_env.THESIS_CAR)
    observer = road_env.TimeDomainPenalty(drives, road_env.THESIS_CAR)
    rng = np.random.default_rng(1)
    nominal = tyre.nominal.parameters
    gains = np.tile([1.0, 3.0, 30.0], (CANDIDATES, 1)) * np.exp(
        rng.uniform(-0.3, 0.3, (CANDIDATES, 3)))
    best = {"tyre-force, new leaks": np.inf, "tyre-force, one leak": np.inf,
            "direct": np.inf, "observer": np.inf}
    worst_difference = 0.0
    with single_threaded_blas():
        for _ in range(args.rounds):
            population = nominal * np.exp(rng.uniform(-0.5, 0.5, (CANDIDATES, 3)))
            one_leak = population.copy()
            one_leak[:, 2] = population[0, 2]
            runs = {"tyre-force, new leaks": (tyre.batch, population),
                    "tyre-force, one leak": (tyre.batch, one_leak),
                    "direct": (lambda p: direct(tyre, p), population),
                    "observer": (observer.batch, gains)}
            results = {}
            for name, (run, argument) in runs.items():
                started = time.perf_counter()
                results[name] = run(argument)
                best[name] = min(best[name], (time.perf_counter() - started) / CANDIDATES)
            worst_difference = max(worst_difference, float(np.max(
                np.abs(results["tyre-force, new leaks"] / results["direct"] - 1))))
    baseline = best["direct"]
    for name, seconds in best.items():
        print(f"{name:>22}: {1e3 * seconds:8.3f} ms a candidate, "
              f"x{baseline / seconds:6.1f} against direct")
    print(f"largest relative difference of the penalty from direct: {worst_difference:.2e}")


if __name__ == "__main__":
    main()
