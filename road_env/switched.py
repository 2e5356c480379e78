"""The switched steady-state predictor: a Kalman predictor that carries the damper's asymmetry.

A passenger car's damper is stiffer in rebound than in compression (three times, commonly).
A linear model with the mean damping misplaces half the damper force at every stroke, and
any linear recovery attributes that force to the road (the fixed-lag smoother and the
observer both stop near 0.24 relative RMS error in 1-20 Hz on the near car of
``benchmarks/eval_calibration.py --sprung-reference``). The switched predictor runs two
steady-state Kalman predictors of the road-augmented quarter car
(:func:`road_env.kalman.road_model_design`), one per damper regime:

* regime 0, compression (the predicted relative velocity ``zu' - zs' > 0``, the convention
  of :class:`road_env.plants.NonlinearQuarterCar`): damping ``cs 2 / (1 + r)``;
* regime 1, rebound: damping ``cs 2 r / (1 + r)``,

with ``r`` the rebound/compression ratio and ``cs`` the mean of the two rates (the linear
equivalent car). Each regime's model is discretised exactly (Van Loan, zero-order hold of
the road's white noise) with its own DARE gains; at every sample the regime is chosen from
the predicted state ``x_{k|k-1}`` and that regime's update ``x_{k+1|k} = A_r x_{k|k-1} +
B_r y_k`` applied, its innovation ``y_k - H_r x_{k|k-1}`` taken with its own measurement
rows ``H_r`` (the body's acceleration holds the damper force). With ``r = 1`` the two
regimes are one and this is the linear predictor.

A per-sample loop: compiled in ``road_env/_quarter_car.c`` where the install built it
(:data:`COMPILED`), else in Python floats for a few signals (some 20 us a sample: 50 000
samples/s, a hundred times real time at 500 Hz) and in numpy over every signal at once for
many (the tuning drives of a calibration).
"""

from __future__ import annotations

import numpy as np

try:  # the compiled loop (optional: built where the install found a C compiler)
    from road_env import _quarter_car
except ImportError:  # pragma: no cover - depends on the install
    _quarter_car = None

__all__ = ["COMPILED", "PYTHON_SIGNALS", "damping_factors", "run_switched"]

#: Whether the compiled loop is here (``hasattr``: an older build lacks the function).
COMPILED = _quarter_car is not None and hasattr(_quarter_car, "switched")


#: Below this many signals the fallback loops in Python floats, one signal at a time; from
#: it on, in numpy over every signal at once.
PYTHON_SIGNALS = 4


def damping_factors(ratio: float) -> tuple[float, float]:
    """``(compression, rebound)`` damping as multiples of the mean ``cs`` for a
    rebound/compression ``ratio``: ``2 / (1 + r)`` and ``2 r / (1 + r)``."""
    r = float(ratio)
    return 2.0 / (1.0 + r), 2.0 * r / (1.0 + r)


def run_switched(a: np.ndarray, b: np.ndarray, h: np.ndarray, y: np.ndarray,
                 state: np.ndarray, compiled: bool | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two-regime predictor over one signal, or several at once.

    Parameters
    ----------
    a, b : numpy.ndarray
        ``(2, n, n)`` and ``(2, n, m)``: the predictor of each regime (compression first).
    h : numpy.ndarray
        ``(2, m, n)``: the measurement rows of each regime.
    y : numpy.ndarray
        ``(n_samples, m)`` accelerations, or ``(n_signals, n_samples, m)``.
    state : numpy.ndarray
        ``(n,)`` (or ``(n_signals, n)``): ``x_{0|-1}``, the state ``[zs, zu, zs', zu', ...,
        zr]``.
    compiled : bool, optional
        Use the compiled loop (default: where it was built).

    Returns
    -------
    e : numpy.ndarray
        ``(..., n_samples, m)`` innovations ``y_k - H_r x_{k|k-1}``.
    road : numpy.ndarray
        ``(..., n_samples)`` predicted road ``zr_{k|k-1}``.
    state : numpy.ndarray
        ``(..., n)``: the state after the last sample (a new array).
    """
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    h = np.ascontiguousarray(h, dtype=float)
    y = np.asarray(y, dtype=float)
    single = y.ndim == 2
    ys = y[None] if single else y
    x = np.array(state, dtype=float).reshape(ys.shape[0], a.shape[1])
    if compiled is None:
        compiled = COMPILED
    if compiled:
        if not COMPILED:
            raise RuntimeError("road_env._quarter_car.switched was not built "
                               "(no C compiler at install)")
        e = np.empty(ys.shape)
        road = np.empty(ys.shape[:2])
        for i in range(ys.shape[0]):
            row = x[i].copy()
            _quarter_car.switched(a, b, h, np.ascontiguousarray(ys[i]), row, e[i], road[i])
            x[i] = row
    elif ys.shape[0] < PYTHON_SIGNALS:
        parts = [_python_loop(a, b, h, ys[i], x[i]) for i in range(ys.shape[0])]
        e = np.array([p[0] for p in parts])
        road = np.array([p[1] for p in parts])
        x = np.array([p[2] for p in parts])
    else:
        e, road, x = _numpy_loop(a, b, h, ys, x)
    if single:
        return e[0], road[0], x[0]
    return e, road, x


def _python_loop(a: np.ndarray, b: np.ndarray, h: np.ndarray, y: np.ndarray, x: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One signal in Python floats (numpy's per-call overhead on five numbers costs more
    than the sums): ``y (N, m)``, ``x (n,)``."""
    a_rows = [a[0].tolist(), a[1].tolist()]
    b_rows = [b[0].tolist(), b[1].tolist()]
    h_rows = [h[0].tolist(), h[1].tolist()]
    xs = x.tolist()
    n, m = len(xs), y.shape[1]
    e = np.empty(y.shape)
    road = np.empty(y.shape[0])
    for k, yk in enumerate(y.tolist()):
        regime = 0 if xs[3] - xs[2] > 0 else 1
        road[k] = xs[n - 1]
        hr = h_rows[regime]
        for j in range(m):
            e[k, j] = yk[j] - sum(hj * xi for hj, xi in zip(hr[j], xs, strict=True))
        ar, br = a_rows[regime], b_rows[regime]
        xs = [sum(aij * xj for aij, xj in zip(ar[i], xs, strict=True))
              + sum(bij * yj for bij, yj in zip(br[i], yk, strict=True)) for i in range(n)]
    return e, road, np.array(xs)


def _numpy_loop(a: np.ndarray, b: np.ndarray, h: np.ndarray, y: np.ndarray, x: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every signal at once, one numpy step per sample: ``y (S, N, m)``, ``x (S, n)``.
    Both regimes' products come from one matrix product each, then the regime picks."""
    n, m = a.shape[1], h.shape[1]
    by_sample = np.ascontiguousarray(y.transpose(1, 0, 2))  # (N, S, m)
    e = np.empty_like(by_sample)
    road = np.empty(by_sample.shape[:2])
    # x @ state_rows -> [A0 x, A1 x, H0 x, H1 x]; y @ input_rows -> [B0 y, B1 y].
    state_rows = np.hstack([a[0].T, a[1].T, h[0].T, h[1].T])
    input_rows = np.hstack([b[0].T, b[1].T])
    for k, yk in enumerate(by_sample):
        compression = (x[:, 3] - x[:, 2] > 0)[:, None]
        road[k] = x[:, -1]
        products = x @ state_rows
        inputs = yk @ input_rows
        e[k] = yk - np.where(compression, products[:, 2 * n:2 * n + m], products[:, 2 * n + m:])
        x = np.where(compression, products[:, :n] + inputs[:, :n],
                     products[:, n:2 * n] + inputs[:, n:])
    return e.transpose(1, 0, 2), road.T, x
