"""``cmaes``: pycma's CMA-ES through ask/tell, bounded by cma, restarted until the budget
is spent: a space-filling sample of the box first (:mod:`optimizers.sampling`), runs from
its best points (then from random points), stopped once coarsely converged, and a last run
that polishes the best point found (the gain penalty has several basins and aliasing bands,
and the budget is a few hundred evaluations). Measured on ``--quick`` (16 seeds): from
random points with ``sigma0`` 0.6, 7 of 16 runs tested worse than random search (two at
G 0.02, H 0.7; others wandered to H ~1e5); from the sample, none did.

pycma draws from numpy's *global* generator and reseeds it when a strategy is created
(and ``seed=0`` means "from the clock"). So the strategy gets a non-zero seed derived from
the run's seed, and every call into cma runs inside :class:`GlobalRandomState`, which swaps
cma's own state of ``np.random`` in and the caller's back out: the caller's ``np.random``
is left exactly as it was, and cma's stream is unaffected by anything the caller does
between calls.
"""

from __future__ import annotations

import math
from typing import Any

import cma
import numpy as np

from optimizers.base import Optimizer, Problem
from optimizers.registry import registry
from optimizers.sampling import best_of_sample, check_sampler, next_start, sample_count

__all__ = ["CMAES", "GlobalRandomState", "cma_seed"]


def cma_seed(seed: int, restart: int = 0) -> int:
    """A non-zero 31-bit seed for cma from the run's seed and the restart number."""
    word = int(np.random.SeedSequence([seed, restart, 0xC3A]).generate_state(1)[0])
    return word % (2**31 - 2) + 1


class GlobalRandomState:
    """A private state of numpy's global generator, swapped in only inside ``with``.

    >>> import numpy as np
    >>> before = np.random.get_state()[1].copy()
    >>> private = GlobalRandomState(seed=1)
    >>> with private:
    ...     _ = np.random.rand()
    >>> bool((np.random.get_state()[1] == before).all())
    True
    """

    def __init__(self, seed: int) -> None:
        self._state = np.random.RandomState(seed).get_state()
        self._saved: Any = None

    def __enter__(self) -> GlobalRandomState:
        # The legacy global generator is what cma draws from: that is the point here.
        self._saved = np.random.get_state()  # noqa: NPY002
        np.random.set_state(self._state)  # noqa: NPY002
        return self

    def __exit__(self, *exc: object) -> None:
        self._state = np.random.get_state()  # noqa: NPY002
        np.random.set_state(self._saved)  # noqa: NPY002
        self._saved = None


@registry.register("cmaes")
class CMAES(Optimizer):
    """CMA-ES (pycma) in the unit box with cma's bound handling and restarts.

    Parameters
    ----------
    sigma0 : float
        Initial step size in the unit box (width 2).
    popsize : int, optional
        Initial population; cma's default ``4 + 3 ln d`` when omitted.
    growth : int
        Factor of the population at each restart: 1 (default) restarts small and often,
        which finds the basins of a low-dimensional, multimodal penalty within a few
        hundred evaluations; 2 is IPOP-CMA-ES.
    polish : float
        Share of the budget kept for a last run from the best point found, with a step an
        eighth of ``sigma0`` and no early stop (0.3: over 8 seeds of the default, quick and
        nonlinear quick problems 0.2 tested 1 % worse, the rough ridge needs the steps).
    tolx, tolfun : float
        A run stops (and the next one starts) when its steps shrink below ``tolx`` (unit
        box) or its penalties spread less than ``tolfun``.
    sample_fraction : float
        Share of the budget (at least ``d + 1`` points; counted in the budget) spent first
        on a space-filling sample, whose best points start the exploring runs; 0: every run
        starts from a random point.
    sampler : {"sobol", "lhs", "random"}
        How the sample covers the box (:func:`optimizers.sampling.space_filling`).
    separation : float
        Least distance (unit box) of a run's start from the starts and best points of
        earlier runs; sample points closer are skipped.
    run_share : float
        Most of the exploring budget (the budget after the sample, less the polish) one
        run may use, so that several of the sample's basins are run: a run in a wide,
        smooth poor basin does not stop early by itself (measured, nonlinear car,
        ``--quick``: with one run taking it all, 2 of 8 seeds ended there).
    """

    def __init__(self, sigma0: float = 0.4, popsize: int | None = None,
                 tolx: float = 0.05, tolfun: float = 1e-4, growth: int = 1,
                 polish: float = 0.3, sample_fraction: float = 0.3, sampler: str = "sobol",
                 separation: float = 0.5, run_share: float = 1 / 3) -> None:
        if not 0 < sigma0 <= 2:
            raise ValueError(f"cmaes: sigma0 must be in (0, 2] (unit box), got {sigma0!r}")
        if popsize is not None and (isinstance(popsize, bool) or not isinstance(popsize, int)
                                    or popsize < 2):
            raise ValueError(f"cmaes: popsize must be an integer >= 2, got {popsize!r}")
        if not 0 < tolx < 1:
            raise ValueError(f"cmaes: tolx must be in (0, 1) (unit box), got {tolx!r}")
        if isinstance(growth, bool) or not isinstance(growth, int) or growth < 1:
            raise ValueError(f"cmaes: growth must be an integer >= 1, got {growth!r}")
        if not tolfun > 0:
            raise ValueError(f"cmaes: tolfun must be positive, got {tolfun!r}")
        if not 0 <= polish < 1:
            raise ValueError(f"cmaes: polish must be in [0, 1), got {polish!r}")
        check_sampler("cmaes", sampler, sample_fraction)
        if isinstance(separation, bool) or not separation >= 0:
            raise ValueError(f"cmaes: separation must be >= 0, got {separation!r}")
        if isinstance(run_share, bool) or not 0 < run_share <= 1:
            raise ValueError(f"cmaes: run_share must be in (0, 1], got {run_share!r}")
        super().__init__(sigma0=sigma0, popsize=popsize, tolx=tolx, tolfun=tolfun,
                         growth=growth, polish=polish, sample_fraction=sample_fraction,
                         sampler=sampler, separation=separation, run_share=run_share)
        self.run_share = float(run_share)
        self.sample_fraction = float(sample_fraction)
        self.sampler = sampler
        self.separation = float(separation)
        self.polish = float(polish)
        self.growth = growth
        self.tolfun = float(tolfun)
        self.tolx = float(tolx)
        self.sigma0 = float(sigma0)
        self.popsize = popsize
        self._stats: dict[str, Any] = {}

    min_dimension = 2

    def search(self, problem: Problem, seed: int) -> None:
        rng = np.random.default_rng([seed, 0xC3A])
        d = problem.dimension
        if d < self.min_dimension:
            raise ValueError(f"cmaes needs at least {self.min_dimension} free gains (pycma "
                             f"has no one-dimensional search), got {d}")
        popsize = self.popsize or 4 + int(3 * np.log(d))
        self._stats = {"restarts": 0, "stops": [], "starts": []}
        restart = 0
        # The last share of the budget polishes the best point found: exploring runs stop
        # coarse (tolx) to leave room for restarts, so the best is refined at the end.
        polish = int(self.polish * problem.remaining)
        # The exploring runs start from the best points of a space-filling sample (the
        # penalty's aliasing bands make it rough: from a random point a run lands in a poor
        # basin, or wanders with a wide step to the edge of the box).
        candidates = list(best_of_sample(problem, sample_count(problem, self.sample_fraction),
                                         rng, self.sampler))
        per_run = max(2 * popsize, math.ceil(self.run_share * (problem.remaining - polish)))
        visited: list[np.ndarray] = []
        while problem.remaining > 0:
            seed_r = cma_seed(seed, restart)
            private = GlobalRandomState(seed_r)
            polishing = problem.remaining <= polish and problem.best_unit is not None
            explore = (problem.remaining if polishing
                       else min(problem.remaining - polish, per_run))
            options = {"bounds": [-1.0, 1.0], "seed": seed_r, "popsize": popsize,
                       "verbose": -9, "verb_log": 0, "verb_disp": 0,
                       "maxfevals": explore,
                       # Converged enough to move on (steps of 5e-2 in the unit box move
                       # the gains by 5-20 %; penalties of a generation within 1e-4):
                       # the budget left goes to restarts in other basins (the sprung-
                       # sensor penalty has two along its G-H ridge).
                       "tolx": 1e-9 if polishing else self.tolx,
                       "tolfun": 1e-12 if polishing else self.tolfun}
            # Then from random points of the whole box once the sample is used up.
            x0 = None if polishing else next_start(candidates, visited, self.separation)
            if x0 is None:
                x0 = problem.best_unit if polishing else rng.uniform(-1.0, 1.0, d)
            sigma = self.sigma0 / 8 if polishing else self.sigma0
            self._stats["starts"].append(np.asarray(x0, dtype=float).tolist())
            with private:
                strategy = cma.CMAEvolutionStrategy(x0, sigma, options)
            used = problem.evaluations
            while problem.remaining > 0 and problem.evaluations - used < explore:
                with private:
                    if strategy.stop():
                        break
                    population = strategy.ask()
                # The last generation is cut to the budget left; it is never told.
                room = min(problem.remaining, explore - (problem.evaluations - used))
                batch = np.array(population[:room])
                penalties = problem.evaluate_unit(batch)
                if len(batch) < len(population):
                    break
                with private:
                    strategy.tell(population, penalties.tolist())
            with private:
                # Why this strategy ended (empty when the budget ended it).
                self._stats["stops"].append(sorted(strategy.stop()))
                best = strategy.result.xbest
            visited += [np.asarray(x0), np.asarray(x0 if best is None else best)]
            restart += 1
            popsize *= self.growth
        self._stats["restarts"] = restart - 1

    def info(self, problem: Problem) -> dict[str, Any]:
        return {**super().info(problem), "restarts": self._stats.get("restarts", 0),
                "stops": self._stats.get("stops", []),
                "starts": self._stats.get("starts", [])}
