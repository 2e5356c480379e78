"""``nelder-mead``: scipy's Nelder-Mead (MATLAB's fminsearch) from random starts.

As in the source's flow chart ("choose initial G and H randomly, ... repeat and change
initial values"): a bounded Nelder-Mead from a random point of the unit box, restarted
from a new random point whenever it converges, until the budget is spent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import minimize

from optimizers.base import Optimizer, Problem
from optimizers.registry import registry

__all__ = ["NelderMead", "initial_simplex", "nelder_mead"]


def initial_simplex(x0: np.ndarray, step: float) -> np.ndarray:
    """``x0`` and ``x0 + step e_i`` (or ``- step`` where that would leave ``[-1, 1]``).

    scipy's default simplex is 5 % of each coordinate, which is no simplex at all near the
    centre of the unit box.
    """
    x0 = np.asarray(x0, dtype=float)
    steps = np.where(x0 + step <= 1.0, step, -step)
    return np.vstack([x0, x0 + np.diag(steps)])


def nelder_mead(problem: Problem, x0: np.ndarray, *, step: float, xatol: float,
                fatol: float) -> np.ndarray:
    """One bounded Nelder-Mead from ``x0`` in the unit box; returns where it converged.

    Raises :class:`~optimizers.base.BudgetExhausted` when the budget runs out first.
    """
    def objective(x: np.ndarray) -> float:
        return float(problem.evaluate_unit(x[None, :])[0])

    d = problem.dimension
    result = minimize(objective, x0, method="Nelder-Mead", bounds=[(-1.0, 1.0)] * d,
                      options={"initial_simplex": initial_simplex(x0, step),
                               "xatol": xatol, "fatol": fatol,
                               "maxfev": max(problem.remaining, 1), "maxiter": 10**9})
    return np.asarray(result.x)


class _NelderMeadOptions:
    def __init__(self, step: float, xatol: float, fatol: float) -> None:
        if not 0 < step <= 1:
            raise ValueError(f"nelder-mead: step must be in (0, 1] (unit box), got {step!r}")
        if not (xatol > 0 and fatol > 0):
            raise ValueError(f"nelder-mead: xatol and fatol must be positive, got {xatol!r}, "
                             f"{fatol!r}")
        self.step, self.xatol, self.fatol = float(step), float(xatol), float(fatol)


@registry.register("nelder-mead")
class NelderMead(Optimizer):
    """Bounded Nelder-Mead from random starting points, restarting until the budget is spent.

    Parameters
    ----------
    step : float
        Edge of the initial simplex in the unit box (0.25: a quarter of a decade of ``G``).
    xatol : float
        Convergence: simplex size in the unit box.
    fatol : float
        Convergence: spread of penalties over the simplex (absolute; good penalties are of
        order 1e-3).
    sample_fraction : float
        Share of the budget (at least ``d + 1`` points) drawn at random first; the first
        simplex starts from the best of them, later restarts from random points.
    """

    def __init__(self, step: float = 0.25, xatol: float = 1e-3, fatol: float = 1e-7,
                 sample_fraction: float = 0.1) -> None:
        self.nm = _NelderMeadOptions(step, xatol, fatol)
        if not 0 <= sample_fraction < 1:
            raise ValueError(f"nelder-mead: sample_fraction must be in [0, 1), "
                             f"got {sample_fraction!r}")
        self.sample_fraction = float(sample_fraction)
        super().__init__(step=step, xatol=xatol, fatol=fatol, sample_fraction=sample_fraction)
        self._starts = 0

    def search(self, problem: Problem, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self._starts = 0
        # The first start is the best of a few random points: in the wide box a start at
        # random lands in a poor basin more often than not (measured: random search won).
        n_sample = min(problem.remaining, max(problem.dimension + 1,
                                               round(self.sample_fraction * problem.remaining)))
        sample = rng.uniform(-1.0, 1.0, (n_sample, problem.dimension))
        start = sample[int(np.argmin(problem.evaluate_unit(sample)))]
        while problem.remaining > 0:
            self._starts += 1
            nelder_mead(problem, start, step=self.nm.step, xatol=self.nm.xatol,
                        fatol=self.nm.fatol)
            start = rng.uniform(-1.0, 1.0, problem.dimension)

    def info(self, problem: Problem) -> dict[str, Any]:
        return {**super().info(problem), "starts": self._starts}
