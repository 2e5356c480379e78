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
(:data:`COMPILED`), else the same arithmetic in Python floats (some 600 times slower,
still some 50 000 samples/s: a hundred times real time at 500 Hz).
"""

from __future__ import annotations

import numpy as np

try:  # the compiled loop (optional: built where the install found a C compiler)
    from road_env import _quarter_car
except ImportError:  # pragma: no cover - depends on the install
    _quarter_car = None

__all__ = ["COMPILED", "damping_factors", "run_switched"]

#: Whether the compiled loop is here (``hasattr``: an older build lacks the function).
COMPILED = _quarter_car is not None and hasattr(_quarter_car, "switched")


def damping_factors(ratio: float) -> tuple[float, float]:
    """``(compression, rebound)`` damping as multiples of the mean ``cs`` for a
    rebound/compression ``ratio``: ``2 / (1 + r)`` and ``2 r / (1 + r)``."""
    r = float(ratio)
    return 2.0 / (1.0 + r), 2.0 * r / (1.0 + r)


def run_switched(a: np.ndarray, b: np.ndarray, h: np.ndarray, y: np.ndarray,
                 state: np.ndarray, compiled: bool | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two-regime predictor over one signal.

    Parameters
    ----------
    a, b : numpy.ndarray
        ``(2, n, n)`` and ``(2, n, m)``: the predictor of each regime (compression first).
    h : numpy.ndarray
        ``(2, m, n)``: the measurement rows of each regime.
    y : numpy.ndarray
        ``(n_samples, m)`` accelerations.
    state : numpy.ndarray
        ``(n,)``: ``x_{0|-1}`` (the state ``[zs, zu, zs', zu', ..., zr]``).
    compiled : bool, optional
        Use the compiled loop (default: where it was built).

    Returns
    -------
    e : numpy.ndarray
        ``(n_samples, m)`` innovations ``y_k - H_r x_{k|k-1}``.
    road : numpy.ndarray
        ``(n_samples,)`` predicted road ``zr_{k|k-1}``.
    state : numpy.ndarray
        ``(n,)``: the state after the last sample (a new array).
    """
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    h = np.ascontiguousarray(h, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    x = np.array(state, dtype=float)
    n_samples, m = y.shape
    e = np.empty((n_samples, m))
    road = np.empty(n_samples)
    if compiled is None:
        compiled = COMPILED
    if compiled:
        if not COMPILED:
            raise RuntimeError("road_env._quarter_car.switched was not built "
                               "(no C compiler at install)")
        _quarter_car.switched(a, b, h, y, x, e, road)
        return e, road, x
    # Python floats: numpy's per-call overhead on five numbers costs more than the sums.
    a_rows = [a[0].tolist(), a[1].tolist()]
    b_rows = [b[0].tolist(), b[1].tolist()]
    h_rows = [h[0].tolist(), h[1].tolist()]
    xs = x.tolist()
    n = len(xs)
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
