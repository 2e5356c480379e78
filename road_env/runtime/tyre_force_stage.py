"""The streaming stage of the tyre-force recovery (:mod:`road_env.tyre_force`).

The recoverer (:class:`road_env.runtime.StreamingRecoverer`) runs one linear stage from the
accelerations to the raw road, ``road = C xi + d q + f . r`` with ``q = h . r`` the input of
the stage's carried recursion and ``f`` a feedthrough of the accelerations. For the
observer ``q = H r`` and ``f = 0``; for the tyre-force recovery ``q = zu''`` (``h = [0,
1]``) drives the leaky double integrator and ``f = [a, b]`` adds the tyre deflection
``a zs'' + b zu''``: exactly :meth:`road_env.TyreForceRecovery.recover`, sample by sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from road_env.tyre_force import TyreForceRecovery

__all__ = ["TyreForceStage"]


@dataclass
class TyreForceStage:
    """The tyre-force recovery of one parameter vector ``[a, b, leak]`` as a recursion."""

    gains: np.ndarray  # [a, b, leak]
    h: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    d: float
    bd1: np.ndarray
    system: Any  # FOHSystem
    feedthrough: np.ndarray

    @classmethod
    def build(cls, gain_file: Any, gains: np.ndarray) -> TyreForceStage:
        """The stage of ``gains`` at the gain file's sample rate.

        Raises
        ------
        ValueError
            If the parameters are not valid (a ratio or the leak not positive).
        """
        recovery = TyreForceRecovery.from_parameters(gains)
        if not recovery.leak > 0:
            raise ValueError("tyre_force.leak must be positive in a stream: the exact double "
                             "integrator drifts without bound")
        system = recovery.integrator(gain_file.sample_rate_hz)
        disc = system.discrete
        return cls(recovery.parameters, np.array([0.0, 1.0]), disc.A, disc.B, disc.C[0],
                   float(disc.D[0]), system.bd1, system, np.array([recovery.a, recovery.b]))
