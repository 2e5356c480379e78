"""Speed of the environments: GainSelection-v0 steps per second, and its batched path.

With the default settings (8 drives x 20 s at 500 Hz, both accelerometers, time-domain
penalty), through ``gymnasium.make`` (so with gymnasium's wrappers):

* **episodes per second**: ``reset(seed)`` + one ``step`` (an episode is one step, so this is
  the env's steps per second as an agent sees it), and ``step`` alone on the same episode;
* **batched path**: ``env.unwrapped.score_population(P x 3)`` on one episode, against the
  same population scored one candidate at a time, two baselines named:
  ``step_same_episode`` (one ``env.step`` per candidate on the same roads, the cheapest
  one-at-a-time path with common random numbers) and ``reset_step`` (``reset(seed)`` +
  ``step`` per candidate, what the plain Gymnasium API gives).
* AdaptiveGain-v0 steps per second (default 60 s drive, 1 s windows), for the RL optimiser;
  and ``evaluate_constant`` (static gains over a whole drive, what the held-out changing
  drives and the oracle run for every gain) against its baseline, the constant action
  stepped window by window (``run_policy``), with the same numbers.

All timed in the same run, best of several repeats (the machines are shared). The penalties
of both paths are compared too.

BLAS threads matter on a shared machine: with two cores busy with other work, OpenBLAS's
default of one thread a core made every step about ten times slower than one thread.
``--blas-threads 1`` (set in the environment before numpy loads) is what a vectorised RL
setup, one env a process, should run with anyway; the script prints what it used.

Run: ``python benchmarks/bench_envs.py [--repeats N] [--population P] [--blas-threads 1]``.
"""

from __future__ import annotations

import argparse
import os
import time

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def best_time(function, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="repeats of each timing")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per timing")
    parser.add_argument("--population", type=int, default=16, help="candidates per batch")
    parser.add_argument("--blas-threads", type=int, default=None,
                        help="limit BLAS threads (default: leave as configured)")
    args = parser.parse_args()
    if args.blas_threads is not None:
        for variable in BLAS_THREAD_VARIABLES:
            os.environ[variable] = str(args.blas_threads)
    # After the thread settings: BLAS reads them when numpy first loads it.
    import gymnasium as gym
    import numpy as np

    import road_env  # noqa: F401 - registers the environments

    settings = {v: os.environ[v] for v in BLAS_THREAD_VARIABLES if v in os.environ}
    print(f"BLAS thread settings: {settings or 'library defaults'} ({os.cpu_count()} CPUs)")

    env = gym.make("road_env/GainSelection-v0")
    core = env.unwrapped
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (args.episodes, core.action_space.shape[0])).astype(
        np.float32)

    def episodes() -> None:
        for i, action in enumerate(actions):
            env.reset(seed=i)
            env.step(action)

    def steps() -> None:
        for action in actions:
            env.step(action)

    env.reset(seed=0)
    env.step(actions[0])  # warm up (imports, first kernels)
    episode_s = best_time(episodes, args.repeats) / args.episodes
    env.reset(seed=0)
    step_s = best_time(steps, args.repeats) / args.episodes
    print(f"GainSelection-v0, defaults ({core.n_roads} drives x {core.duration:g} s at "
          f"{core.fs:g} Hz, sensors={core.sensors}, penalty={core.penalty_kind}):")
    print(f"  reset+step: {1 / episode_s:8.1f} episodes (= steps)/s  ({episode_s * 1e3:.2f} ms)")
    print(f"  step only : {1 / step_s:8.1f} steps/s  ({step_s * 1e3:.2f} ms)")

    population = core.action_to_gains(
        rng.uniform(-0.6, 0.6, (args.population, core.action_space.shape[0])))
    seed = 123
    env.reset(seed=seed)
    batch_s = best_time(lambda: core.score_population(population), args.repeats)
    population_actions = core.gains_to_action(population)

    def step_same_episode() -> np.ndarray:
        return np.array([-env.step(action)[1] for action in population_actions])

    def reset_step() -> np.ndarray:
        out = []
        for action in population_actions:
            env.reset(seed=seed)
            out.append(-env.step(action)[1])
        return np.array(out)

    same_s = best_time(step_same_episode, args.repeats)
    reset_s = best_time(reset_step, args.repeats)
    batched = core.score_population(population)
    differences = np.max(np.abs(batched - step_same_episode()) / batched)
    print(f"batched path, population {args.population}:")
    print(f"  score_population          : {batch_s * 1e3:8.1f} ms "
          f"({batch_s / args.population * 1e3:.2f} ms a candidate)")
    for name, seconds in (("step_same_episode", same_s), ("reset_step", reset_s)):
        print(f"  baseline {name:<17}: {seconds * 1e3:8.1f} ms   "
              f"ratio {seconds / batch_s:5.2f}x")
    print(f"  largest relative difference of the penalties (float32 actions): "
          f"{differences:.1e}")

    adaptive = gym.make("road_env/AdaptiveGain-v0")
    adaptive.reset(seed=0)
    n_windows = adaptive.unwrapped.n_windows
    window_actions = rng.uniform(-1, 1, (n_windows, actions.shape[1])).astype(np.float32)

    def drive() -> None:
        adaptive.reset(seed=0)
        for action in window_actions:
            adaptive.step(action)

    drive_s = best_time(drive, args.repeats)
    print(f"AdaptiveGain-v0, defaults ({n_windows} windows of "
          f"{adaptive.unwrapped.window_s:g} s, random gains every window):")
    print(f"  {n_windows / drive_s:8.0f} steps/s including the reset "
          f"({drive_s * 1e3:.1f} ms a drive)")

    core_adaptive = adaptive.unwrapped
    constant = window_actions[0]
    gains = core_adaptive.action_to_gains(constant)  # the lead-in too, as evaluate_constant
    fast_s = best_time(lambda: core_adaptive.evaluate_constant(gains, 0), args.repeats)
    loop_s = best_time(lambda: core_adaptive.run_policy(lambda _obs: constant, 0, gains),
                       args.repeats)
    fast = core_adaptive.evaluate_constant(gains, 0).penalties
    loop = core_adaptive.run_policy(lambda _obs: constant, 0, gains).penalties
    print(f"  evaluate_constant: {fast_s * 1e3:.1f} ms a drive; baseline run_policy (constant "
          f"action, window by window) {loop_s * 1e3:.1f} ms, ratio {loop_s / fast_s:.1f}x; "
          f"largest relative difference of the window penalties "
          f"{np.max(np.abs(fast - loop) / loop):.1e}")


if __name__ == "__main__":
    main()
