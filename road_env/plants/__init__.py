"""Plants: the vehicles behind the data.

* :class:`LinearQuarterCar` -- the linear quarter car, exact (the observer's own model);
* :class:`NonlinearQuarterCar` -- asymmetric damper, progressive spring, bump stop, tyre
  lift-off, integrated by fixed-step RK4 (compiled; :func:`scipy.integrate.solve_ivp`
  as the reference);
* :class:`HalfCar` -- body bounce and pitch on two axles with the wheelbase delay, exact.

Each satisfies the :class:`Plant` protocol: ``sensors``, ``car``,
``measure(road, fs, speed=None)`` and ``perturbed(rng, spread)``.
"""

from road_env.plants.base import GRAVITY, Plant
from road_env.plants.half_car import DEFAULT_HALF_CAR, HalfCar
from road_env.plants.linear import LinearQuarterCar
from road_env.plants.nonlinear_quarter_car import NonlinearQuarterCar, QuarterCarResponse

__all__ = [
    "DEFAULT_HALF_CAR",
    "GRAVITY",
    "HalfCar",
    "LinearQuarterCar",
    "NonlinearQuarterCar",
    "Plant",
    "QuarterCarResponse",
]
