"""Cost of the plants against the exact linear quarter car, measured in the same run.

Prints seconds per 20 s drive at 500 Hz (class C, 20 m/s) and the ratio to the baseline
``LinearQuarterCar.measure``; the nonlinear car by its default fixed-step RK4 (compiled, and
the same arithmetic in Python), and by RK45 (``solve_ivp``) at two tolerances, alone and
batched (``solve_ivp`` integrates a batch in one call).

Run: ``PYTHONPATH=$PWD python benchmarks/bench_plants.py``.
"""

from __future__ import annotations

import time

import numpy as np

import road_env
from road_env.plants import DEFAULT_HALF_CAR, LinearQuarterCar, NonlinearQuarterCar
from road_env.plants.nonlinear_quarter_car import COMPILED, rk4_states


def best_of(repeats: int, call) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    spec = road_env.Randomisation(road_classes=("C",), speed_range=(20.0, 20.0))
    drives = road_env.draw_road_set(np.random.default_rng(0), 4, duration=20.0, fs=500.0,
                                    randomisation=spec)
    road = drives.road
    baseline = best_of(5, lambda: LinearQuarterCar().measure(road[0], 500.0))
    print(f"baseline LinearQuarterCar.measure: {baseline * 1e3:.2f} ms per drive")
    constants = NonlinearQuarterCar()._constants()
    substeps = NonlinearQuarterCar().substeps(500.0)  # the default 0.5 ms steps
    cases = {
        "half car (exact, 2 inputs)": (3, lambda: DEFAULT_HALF_CAR.measure(road[0], 500.0,
                                                                          20.0), 1),
        "nonlinear RK4 0.5 ms (default), compiled, 1 drive": (
            5, lambda: rk4_states(road[:1], 500.0, substeps, constants, compiled=True), 1),
        "nonlinear RK4 0.5 ms, in Python, 1 drive": (
            1, lambda: rk4_states(road[:1], 500.0, substeps, constants, compiled=False), 1),
        "nonlinear RK45 rtol 1e-6, 1 drive": (1, lambda: NonlinearQuarterCar(
            integrator="rk45").measure(road[0], 500.0), 1),
        "nonlinear RK45 rtol 1e-7, 1 drive": (1, lambda: NonlinearQuarterCar(
            integrator="rk45", rtol=1e-7, atol=1e-9).measure(road[0], 500.0), 1),
        "nonlinear RK45 rtol 1e-6, 4 drives batched": (1, lambda: NonlinearQuarterCar(
            integrator="rk45", rtol=1e-6, atol=1e-8).measure(road, 500.0), 4),
    }
    if not COMPILED:
        del cases["nonlinear RK4 0.5 ms (default), compiled, 1 drive"]
    for name, (repeats, call, n) in cases.items():
        seconds = best_of(repeats, call) / n
        print(f"{name}: {seconds * 1e3:.1f} ms per drive, {seconds / baseline:.0f}x baseline")


if __name__ == "__main__":
    main()
