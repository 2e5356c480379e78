"""Whether a bound of the gain box, rather than the penalty, chose an optimiser's gains.

A gain on a bound is only a problem when the penalty would still fall beyond it: with both
accelerometers, say, the penalty flattens above ``H_unsprung ~ 1e4`` and any gain past that
is as good as the bound. :func:`binding_bounds` therefore evaluates the objective with each
gain that sits on a bound moved 10 % further out (outside the box: the penalty takes any
positive gains) and reports the bound only when that lowers the penalty: at a bound that
binds the penalty falls outwards (on a ridge, such as the body sensor's G-H one, only a
small step with the other gains held finds that).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from road_env.gains import GainBounds

__all__ = ["ON_BOUND_UNIT", "binding_bounds", "on_bounds"]

#: A gain within this distance of +-1 in the unit box sits on its bound.
ON_BOUND_UNIT = 1e-3


def on_bounds(bounds: GainBounds, gains: np.ndarray) -> list[tuple[int, str]]:
    """``(index, "low" | "high")`` of every gain on a bound of ``bounds``."""
    unit = bounds.to_unit(np.asarray(gains, dtype=float))
    return [(i, "low" if u < 0 else "high") for i, u in enumerate(unit)
            if abs(u) > 1.0 - ON_BOUND_UNIT]


def binding_bounds(objective: Callable[[np.ndarray], np.ndarray], bounds: GainBounds,
                   gains: np.ndarray, *, factor: float = 1.1,
                   tolerance: float = 1e-4) -> list[str]:
    """The bounds that hold ``gains`` back: ``["G high", ...]``, empty if none.

    Parameters
    ----------
    objective : callable
        Physical gains ``(P, d)`` to penalties ``(P,)`` (a training objective).
    bounds : GainBounds
        The box the gains were searched in.
    gains : numpy.ndarray
        Physical ``[G, H...]`` found.
    factor : float
        How far beyond the bound to look (10 %).
    tolerance : float
        Relative improvement beyond the bound that counts.
    """
    gains = np.asarray(gains, dtype=float).reshape(-1)
    marks = on_bounds(bounds, gains)
    if not marks:
        return []
    beyond = np.tile(gains, (len(marks), 1))
    # A box of free gains (optimizers.problem.SubBox) indexes them among the full gains.
    columns = getattr(bounds, "free", range(gains.size))
    for row, (i, side) in enumerate(marks):
        beyond[row, columns[i]] *= factor if side == "high" else 1.0 / factor
    here = float(objective(gains[None, :])[0])
    there = np.asarray(objective(beyond), dtype=float)
    return [f"{bounds.names[i]} {side}" for (i, side), value in zip(marks, there, strict=True)
            if value < here - tolerance * abs(here)]
