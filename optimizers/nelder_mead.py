"""``nelder-mead``: scipy's Nelder-Mead (MATLAB's fminsearch), multi-start.

The source's flow chart says "choose initial G and H randomly, ... repeat and change
initial values". On the body-sensor penalty, whose bands of aliasing make it rough, a start
at random lands in a poor basin about half the time (measured on ``--quick``: two seeds of
four ended at G 1, H 0.7, three times worse than random search). So the first share of
the budget goes to a space-filling sample of the log box (:mod:`optimizers.sampling`, a
Latin hypercube by default), a bounded Nelder-Mead starts from its best point, and
whenever one converges the next starts from the next-best sample point, then from random
points once the sample is used up, until the budget is spent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import minimize

from optimizers.base import Optimizer, Problem
from optimizers.registry import registry
from optimizers.sampling import best_of_sample, check_sampler, next_start, sample_count

__all__ = ["POLISH_FATOL", "POLISH_XATOL", "NelderMead", "initial_simplex", "nelder_mead"]


def initial_simplex(x0: np.ndarray, step: float) -> np.ndarray:
    """``x0`` and ``x0 + step e_i`` (or ``- step`` where that would leave ``[-1, 1]``).

    scipy's default simplex is 5 % of each coordinate, which is no simplex at all near the
    centre of the unit box.
    """
    x0 = np.asarray(x0, dtype=float)
    steps = np.where(x0 + step <= 1.0, step, -step)
    return np.vstack([x0, x0 + np.diag(steps)])


def nelder_mead(problem: Problem, x0: np.ndarray, *, step: float, xatol: float,
                fatol: float, maxfev: int | None = None) -> np.ndarray:
    """One bounded Nelder-Mead from ``x0`` in the unit box; returns where it converged.

    ``maxfev`` caps its evaluations (scipy may go over by the few of its last iteration);
    the budget left when omitted. Raises :class:`~optimizers.base.BudgetExhausted` when
    the budget runs out first.
    """
    def objective(x: np.ndarray) -> float:
        return float(problem.evaluate_unit(x[None, :])[0])

    d = problem.dimension
    cap = problem.remaining if maxfev is None else min(problem.remaining, maxfev)
    result = minimize(objective, x0, method="Nelder-Mead", bounds=[(-1.0, 1.0)] * d,
                      options={"initial_simplex": initial_simplex(x0, step),
                               "xatol": xatol, "fatol": fatol,
                               "maxfev": max(cap, 1), "maxiter": 10**9})
    return np.asarray(result.x)


class _NelderMeadOptions:
    def __init__(self, step: float, xatol: float, fatol: float) -> None:
        if not 0 < step <= 1:
            raise ValueError(f"nelder-mead: step must be in (0, 1] (unit box), got {step!r}")
        if not (xatol > 0 and fatol > 0):
            raise ValueError(f"nelder-mead: xatol and fatol must be positive, got {xatol!r}, "
                             f"{fatol!r}")
        self.step, self.xatol, self.fatol = float(step), float(xatol), float(fatol)


#: Tolerances of the last run, which polishes the best point found.
POLISH_XATOL, POLISH_FATOL = 1e-3, 1e-7


@registry.register("nelder-mead")
class NelderMead(Optimizer):
    """Multi-start bounded Nelder-Mead: from the best points of a space-filling sample,
    each run stopped once coarsely converged, and a last run polishing the best point.

    The whole search spends one budget, sample included: the sample first, then runs from
    its points best first (skipping any within ``separation`` of an earlier run's start or
    end, which would find the same basin again), then from random points once the sample is
    used up, and the last ``polish`` share of the budget refines the best point found.

    Parameters
    ----------
    step : float
        Edge of the initial simplex in the unit box (0.25: three quarters of a decade of
        ``G`` in the default box); a quarter of it for the polishing run.
    xatol : float
        An exploring run has converged when its simplex is smaller than this (unit box:
        0.05 moves the gains by 5-20 %) ...
    fatol, rtol : float
        ... and the penalties over its simplex spread less than ``max(fatol, rtol * best
        penalty so far)``: differences far below the training-to-test gap are not worth
        the budget that other basins could use.
    sample_fraction : float
        Share of the budget (at least ``d + 1`` points) spent first on the sample; 0: no
        sample, the first start is random.
    sampler : {"sobol", "lhs", "random"}
        How the sample covers the box (:func:`optimizers.sampling.space_filling`).
    separation : float
        Least distance (unit box) of a new start from the starts and ends of earlier runs.
    polish : float
        Share of the budget kept for the last run from the best point found (step
        ``step / 4``, tolerances :data:`POLISH_XATOL`, :data:`POLISH_FATOL`); 0: none.
    """

    def __init__(self, step: float = 0.25, xatol: float = 0.05, fatol: float = 1e-7,
                 sample_fraction: float = 0.3, sampler: str = "sobol",
                 separation: float = 0.5, rtol: float = 1e-2, polish: float = 0.2) -> None:
        self.nm = _NelderMeadOptions(step, xatol, fatol)
        check_sampler("nelder-mead", sampler, sample_fraction)
        for name, value in (("separation", separation), ("rtol", rtol)):
            if isinstance(value, bool) or not value >= 0:
                raise ValueError(f"nelder-mead: {name} must be >= 0, got {value!r}")
        if isinstance(polish, bool) or not 0 <= polish < 1:
            raise ValueError(f"nelder-mead: polish must be in [0, 1), got {polish!r}")
        self.sample_fraction = float(sample_fraction)
        self.sampler = sampler
        self.separation = float(separation)
        self.rtol = float(rtol)
        self.polish = float(polish)
        super().__init__(step=step, xatol=xatol, fatol=fatol, sample_fraction=sample_fraction,
                         sampler=sampler, separation=separation, rtol=rtol, polish=polish)
        self._starts = 0

    def search(self, problem: Problem, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self._starts = 0
        # Rough landscape (aliasing bands): a random start lands in a poor basin about half
        # the time, so start from the best of a sample that covers the box evenly.
        candidates = list(best_of_sample(problem, sample_count(problem, self.sample_fraction),
                                         rng, self.sampler))
        polish = min(round(self.polish * problem.budget), problem.remaining - 1)
        visited: list[np.ndarray] = []
        while problem.remaining > polish:
            start = next_start(candidates, visited, self.separation)
            if start is None:
                start = rng.uniform(-1.0, 1.0, problem.dimension)
            self._starts += 1
            fatol = max(self.nm.fatol, self.rtol * abs(problem.best_penalty))
            end = nelder_mead(problem, start, step=self.nm.step, xatol=self.nm.xatol,
                              fatol=fatol, maxfev=problem.remaining - polish)
            visited += [start, end]
        while problem.remaining > 0:
            self._starts += 1
            nelder_mead(problem, problem.best_unit, step=self.nm.step / 4,
                        xatol=POLISH_XATOL, fatol=POLISH_FATOL)

    def info(self, problem: Problem) -> dict[str, Any]:
        return {**super().info(problem), "starts": self._starts}
