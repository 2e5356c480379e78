"""Space-filling samples of the unit box, the starting points of the local searches.

The body-sensor penalty is rough: bands of H where an observer mode above the Nyquist
frequency aliases (see the README's "What RL would need"), with the good region a narrow
band of G. A local method started at one point lands in whatever basin is nearest, so the
plug-ins first spend a share of their budget on a sample that covers the box evenly and
start from its best points, as practitioners do on rough landscapes (multi-start local
search). A Latin hypercube (or scrambled Sobol points) covers every gain's range in equal
strata, where as many uniform random points leave gaps and clumps.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import qmc

from optimizers.base import Problem

__all__ = ["SAMPLERS", "best_of_sample", "check_sampler", "next_start", "sample_count",
           "space_filling"]

#: The samplers a plug-in's ``sampler`` option accepts.
SAMPLERS = ("lhs", "sobol", "random")


def check_sampler(owner: str, sampler: str, fraction: float) -> None:
    """Raise a clear error for a bad ``sampler`` or ``sample_fraction`` of plug-in ``owner``."""
    if sampler not in SAMPLERS:
        raise ValueError(f"{owner}: sampler must be one of {', '.join(SAMPLERS)}, "
                         f"got {sampler!r}")
    if isinstance(fraction, bool) or not 0 <= fraction < 1:
        raise ValueError(f"{owner}: sample_fraction must be in [0, 1), got {fraction!r}")


def space_filling(n: int, d: int, rng: np.random.Generator, sampler: str = "lhs"
                  ) -> np.ndarray:
    """``n`` points of the unit box ``[-1, 1]^d``.

    Parameters
    ----------
    n, d : int
        Points and dimension.
    rng : numpy.random.Generator
        The only source of randomness (the scrambling, or the points themselves).
    sampler : {"lhs", "sobol", "random"}
        A Latin hypercube (every gain's range cut in ``n`` equal strata, one point in
        each), the first ``n`` points of a scrambled Sobol sequence, or uniform points.

    Examples
    --------
    >>> import numpy as np
    >>> x = space_filling(4, 2, np.random.default_rng(0))
    >>> np.sort(np.floor((x + 1) / 2 * 4), axis=0).T   # one point per stratum of each gain
    array([[0., 1., 2., 3.],
           [0., 1., 2., 3.]])
    """
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if n <= 0:
        return np.empty((0, d))
    if sampler == "random":
        return rng.uniform(-1.0, 1.0, (n, d))
    if sampler == "lhs":
        unit = qmc.LatinHypercube(d, rng=rng).random(n)
    else:
        # Sobol points balance in powers of two: draw the next one and keep the first n.
        unit = qmc.Sobol(d, rng=rng).random_base2(math.ceil(math.log2(n)))[:n]
    return 2.0 * unit - 1.0


def sample_count(problem: Problem, fraction: float) -> int:
    """Points of the initial sample: ``fraction`` of the budget left, at least ``d + 1``
    (a simplex's worth) and at most the budget left; 0 when ``fraction`` is 0."""
    if fraction <= 0:
        return 0
    return min(problem.remaining, max(problem.dimension + 1,
                                      round(fraction * problem.remaining)))


def best_of_sample(problem: Problem, n: int, rng: np.random.Generator,
                   sampler: str = "lhs") -> np.ndarray:
    """Evaluate a space-filling sample of ``n`` points; return them best first, ``(n, d)``."""
    sample = space_filling(n, problem.dimension, rng, sampler)
    if n == 0:
        return sample
    penalties = problem.evaluate_unit(sample)
    return sample[np.argsort(penalties, kind="stable")]


def next_start(candidates: list[np.ndarray], visited: list[np.ndarray], separation: float
               ) -> np.ndarray | None:
    """Pop the first of ``candidates`` (best first) at least ``separation`` away from every
    ``visited`` point (starts and ends of earlier local runs, whose basins are known);
    ``None`` when none is left. Candidates too close are dropped.

    >>> import numpy as np
    >>> candidates = [np.array([0.0, 0.0]), np.array([0.1, 0.0]), np.array([0.9, 0.9])]
    >>> next_start(candidates, [np.array([0.05, 0.0])], 0.5)
    array([0.9, 0.9])
    >>> candidates, next_start(candidates, [], 0.5)
    ([], None)
    """
    while candidates:
        x = candidates.pop(0)
        if all(np.linalg.norm(x - y) >= separation for y in visited):
            return x
    return None
