"""Time the ``rl`` plug-in's PPO training per window with one BLAS thread and with BLAS's own.

The environment's steps are small matrix functions (``scipy.linalg.expm`` of the observer
for every new gain, FOH simulation of one window); BLAS threads only add overhead to them.

* fast path: one BLAS thread and one torch thread (what :mod:`optimizers.rl` does);
* baseline (named ``blas-default``): BLAS's default thread count, one torch thread.

Both run the same seeded training (so the same windows) on the default problem of
``python -m optimizers.compare`` (sprung accelerometer, 20 s drives at 500 Hz), interleaved,
best of several repeats (the machines are shared). The script prints ms per window, the
ratio, and what the default comparison's rl part costs (3 seeds x
:data:`optimizers.rl.DEFAULT_TIMESTEPS` windows). Expected: ratio >= 1; measured 2.8 on a
busy 2-core machine (load ~2.5).

Run: ``python benchmarks/bench_rl_training.py [--windows N] [--repeats N]``.
"""

from __future__ import annotations

import argparse
import time

import torch
from threadpoolctl import threadpool_limits

from optimizers.adaptive import make_env
from optimizers.problem import ProblemSettings
from optimizers.rl import DEFAULT_TIMESTEPS


def train_seconds(windows: int, one_blas_thread: bool) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    settings = ProblemSettings(sensors="sprung")
    torch.set_num_threads(1)
    model = PPO("MlpPolicy", make_env(settings), n_steps=256, batch_size=64, seed=0,
                device="cpu", policy_kwargs={"net_arch": [32, 32]})
    model.set_logger(Logger(folder=None, output_formats=[]))  # no $TMPDIR/SB3-<time> folder
    started = time.perf_counter()
    if one_blas_thread:
        with threadpool_limits(limits=1):
            model.learn(windows)
    else:
        model.learn(windows)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    fast, base = [], []
    for _ in range(args.repeats):
        fast.append(train_seconds(args.windows, True))
        base.append(train_seconds(args.windows, False))
    per_fast = 1e3 * min(fast) / args.windows
    per_base = 1e3 * min(base) / args.windows
    print(f"one BLAS thread: {per_fast:.2f} ms/window; blas-default: {per_base:.2f} ms/window; "
          f"ratio blas-default / one thread = {per_base / per_fast:.2f}")
    print(f"default comparison's rl training: 3 seeds x {DEFAULT_TIMESTEPS} windows = "
          f"{3 * DEFAULT_TIMESTEPS * per_fast / 1e3:.0f} s at one BLAS thread")


if __name__ == "__main__":
    main()
