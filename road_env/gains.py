"""Recovery parameters in physical units and their bounds, with a log-scaled unit box.

Optimisers and agents search a box ``[-1, 1]^d``; the observer wants ``G`` (1/s) and one
``H`` per accelerometer, which span decades (:class:`GainBounds`); the tyre-force recovery
wants its two ratios and its leak rate (:class:`TyreForceBounds`). Both map between the
box and physical values on a logarithmic scale, with the same methods, so optimisers and
environments take either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from road_env.statespace import SENSOR_SETS, SensorSet, sensor_names

__all__ = [
    "DEFAULT_G_RANGE",
    "DEFAULT_H_RANGE",
    "DEFAULT_LEAK_RANGE",
    "DEFAULT_RATIO_SPAN",
    "GainBounds",
    "TyreForceBounds",
]

#: Forgetting rate G in 1/s: a 20 s to a 0.05 s time constant.
DEFAULT_G_RANGE = (0.05, 20.0)
#: Gain per accelerometer, s (road metres per m/s^2 of error, per second).
DEFAULT_H_RANGE = (0.01, 1000.0)
#: Tyre-force ratios ``ms/kt`` and ``mu/kt`` searched from nominal / span to nominal * span.
DEFAULT_RATIO_SPAN = 2.0
#: Leak rate of the tyre-force double integration, 1/s: a 3333 s to a 33 s time constant,
#: centred (on the log scale) on :data:`road_env.tyre_force.DEFAULT_LEAK`, 0.003 1/s.
DEFAULT_LEAK_RANGE = (0.0003, 0.03)


def _check_range(owner: str, name: str, value: tuple[float, float]) -> tuple[float, float]:
    low, high = (float(v) for v in value)
    if not (0 < low < high and math.isfinite(high)):
        raise ValueError(f"{owner}.{name} must be 0 < low < high, got {value!r}")
    return low, high


class _LogBox:
    """The log-scaled map between ``[-1, 1]^d`` and ``[lower, upper]`` (shared code)."""

    dimension: int
    lower: np.ndarray
    upper: np.ndarray

    def _what(self) -> str:
        raise NotImplementedError

    def _check(self, values: np.ndarray, what: str) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        if values.shape[-1:] != (self.dimension,):
            raise ValueError(f"{what} must have {self.dimension} entries ({self._what()}), "
                             f"got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{what} must be finite, got {values.tolist()}")
        return values

    def to_physical(self, unit: np.ndarray) -> np.ndarray:
        """Map points of ``[-1, 1]^d`` (clipped to it) to physical values.

        Works on the last axis, so a population ``(n, d)`` maps in one call.
        """
        unit = np.clip(self._check(unit, "action"), -1.0, 1.0)
        log_low, log_high = np.log(self.lower), np.log(self.upper)
        return np.exp(log_low + 0.5 * (unit + 1.0) * (log_high - log_low))

    def to_unit(self, gains: np.ndarray) -> np.ndarray:
        """Map physical values (clipped into the bounds) to ``[-1, 1]^d``."""
        gains = self._check(gains, "gains")
        if np.any(gains <= 0):
            raise ValueError(f"gains must be positive to map on a log scale, got {gains.tolist()}")
        gains = np.clip(gains, self.lower, self.upper)
        log_low, log_high = np.log(self.lower), np.log(self.upper)
        return 2.0 * (np.log(gains) - log_low) / (log_high - log_low) - 1.0

    def contains(self, gains: np.ndarray) -> bool:
        """Whether the physical values lie inside the bounds."""
        gains = self._check(gains, "gains")
        return bool(np.all((gains >= self.lower) & (gains <= self.upper)))


@dataclass(frozen=True)
class GainBounds(_LogBox):
    """Bounds of ``(G, H)``, log-scaled.

    Parameters
    ----------
    sensors : {"sprung", "unsprung", "both"}
        Sensor set: one ``H`` per accelerometer.
    g_range : (float, float)
        ``(low, high)`` of ``G`` in 1/s, ``0 < low < high``.
    h_range : (float, float)
        ``(low, high)`` of every ``H``, ``0 < low < high``.

    Examples
    --------
    >>> bounds = GainBounds("both")
    >>> bounds.to_physical([0.0, 0.0, 0.0]).round(3)
    array([1.   , 3.162, 3.162])
    """

    sensors: SensorSet = "both"
    g_range: tuple[float, float] = DEFAULT_G_RANGE
    h_range: tuple[float, float] = DEFAULT_H_RANGE

    def __post_init__(self) -> None:
        if self.sensors not in SENSOR_SETS:
            raise ValueError(f"unknown sensor set {self.sensors!r}; "
                             f"choose one of {list(SENSOR_SETS)}")
        for name in ("g_range", "h_range"):
            object.__setattr__(self, name, _check_range("GainBounds", name,
                                                        getattr(self, name)))

    @property
    def dimension(self) -> int:
        """``1 + number of accelerometers``."""
        return 1 + len(sensor_names(self.sensors))

    @property
    def names(self) -> tuple[str, ...]:
        """``("G", "H_sprung", ...)`` in vector order."""
        return ("G", *(f"H_{name.removesuffix('_accel')}" for name in sensor_names(self.sensors)))

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.g_range[0]] + [self.h_range[0]] * (self.dimension - 1))

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.g_range[1]] + [self.h_range[1]] * (self.dimension - 1))

    def _what(self) -> str:
        return f"G then one H per accelerometer of {self.sensors!r}"


@dataclass(frozen=True)
class TyreForceBounds(_LogBox):
    """Bounds of the tyre-force parameters ``[a, b, leak]``, log-scaled.

    Parameters
    ----------
    a_range : (float, float)
        ``(low, high)`` of ``a = ms / kt``, s^2.
    b_range : (float, float)
        ``(low, high)`` of ``b = mu / kt``, s^2.
    leak_range : (float, float)
        ``(low, high)`` of the leak rate of the double integration, 1/s.

    Examples
    --------
    >>> from road_env import THESIS_CAR
    >>> bounds = TyreForceBounds.around(THESIS_CAR)
    >>> bounds.to_physical([0.0, 0.0, 0.0])  # the nominal ratios and the default leak
    array([0.00333333, 0.00033333, 0.003     ])
    """

    a_range: tuple[float, float]
    b_range: tuple[float, float]
    leak_range: tuple[float, float] = DEFAULT_LEAK_RANGE

    def __post_init__(self) -> None:
        for name in ("a_range", "b_range", "leak_range"):
            object.__setattr__(self, name, _check_range("TyreForceBounds", name,
                                                        getattr(self, name)))

    @classmethod
    def around(cls, car, span: float = DEFAULT_RATIO_SPAN,
               leak_range: tuple[float, float] = DEFAULT_LEAK_RANGE) -> TyreForceBounds:
        """Ratios from ``nominal / span`` to ``nominal * span`` about ``car``'s
        (``ms / kt``, ``mu / kt``), the unit box's centre."""
        span = float(span)
        if not (math.isfinite(span) and span > 1):
            raise ValueError(f"ratio span must be > 1, got {span!r}")
        a, b = car.ms / car.kt, car.mu / car.kt
        return cls((a / span, a * span), (b / span, b * span), leak_range)

    #: Both accelerometers: the structure measures the tyre force.
    sensors = "both"

    @property
    def dimension(self) -> int:
        return 3

    @property
    def names(self) -> tuple[str, ...]:
        return ("a", "b", "leak")

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.a_range[0], self.b_range[0], self.leak_range[0]])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.a_range[1], self.b_range[1], self.leak_range[1]])

    def _what(self) -> str:
        return "a = ms/kt, b = mu/kt, leak"
