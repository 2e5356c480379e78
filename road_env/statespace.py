"""State-space form of the quarter car, with a choice of accelerometers.

The source writes the model in second-order form, ``z'' = -M^-1 C z' - M^-1 K z + M^-1 F u``
with ``z = [zs, zu]``, and takes the first-order form with state ``x = [zs, zu, zs', zu']``,
input ``u`` (road elevation under the tyre, m) and output ``y`` (the measured vertical
accelerations, m/s^2). The output rows are the last two rows of ``A`` and ``B``, so ``D`` is
not zero: the tyre feeds the road straight into the unsprung acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np

from road_env.vehicle import QuarterCar

if TYPE_CHECKING:
    import control

__all__ = ["SENSOR_SETS", "SensorSet", "StateSpaceModel", "quarter_car_model", "sensor_names"]

SensorSet = Literal["sprung", "unsprung", "both"]
SENSOR_SETS: tuple[str, ...] = get_args(SensorSet)

_SENSOR_ROWS: dict[str, tuple[int, ...]] = {"sprung": (0,), "unsprung": (1,), "both": (0, 1)}
_SENSOR_COLUMN_NAMES = ("sprung_accel", "unsprung_accel")


def _check_sensors(sensors: str) -> tuple[int, ...]:
    try:
        return _SENSOR_ROWS[sensors]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown sensor set {sensors!r}; choose one of {list(SENSOR_SETS)}") from None


def sensor_names(sensors: SensorSet) -> tuple[str, ...]:
    """Names of the accelerometer channels of a sensor set, in output order.

    These are also the column names the runtime's CSV input uses.
    """
    return tuple(_SENSOR_COLUMN_NAMES[i] for i in _check_sensors(sensors))


@dataclass(frozen=True)
class StateSpaceModel:
    """Continuous-time ``x' = A x + B u``, ``y = C x + D u``.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        System matrices, shapes ``(n, n)``, ``(n, 1)``, ``(m, n)`` and ``(m, 1)``.
    sensors : str
        The sensor set the output rows belong to.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    sensors: str

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def to_control(self) -> control.StateSpace:
        """The same model as a :class:`control.StateSpace`."""
        import control  # here, not at module import: it pulls in matplotlib (0.4 s)

        return control.ss(self.A, self.B, self.C, self.D)


def quarter_car_model(car: QuarterCar, sensors: SensorSet = "both") -> StateSpaceModel:
    """State-space model of a quarter car from road elevation to accelerations.

    Parameters
    ----------
    car : QuarterCar
        Vehicle parameters.
    sensors : {"sprung", "unsprung", "both"}
        Which accelerometers exist: the rows of ``C`` and ``D`` that are kept, in the order
        sprung, unsprung.

    Returns
    -------
    StateSpaceModel
        ``x = [zs, zu, zs', zu']``, ``u`` = road elevation (m), ``y`` = accelerations (m/s^2).

    Examples
    --------
    >>> from road_env import THESIS_CAR, quarter_car_model
    >>> quarter_car_model(THESIS_CAR, "unsprung").D
    array([[3000.]])
    """
    rows = _check_sensors(sensors)
    mass = np.diag([car.ms, car.mu])
    damping = np.array([[car.cs, -car.cs], [-car.cs, car.cs]])
    stiffness = np.array([[car.ks, -car.ks], [-car.ks, car.ks + car.kt]])
    force = np.array([[0.0], [car.kt]])
    m_inv = np.linalg.inv(mass)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-m_inv @ stiffness, -m_inv @ damping]])
    b = np.vstack([np.zeros((2, 1)), m_inv @ force])
    # The accelerations are the second half of x', so C and D are the rows of A and B.
    c = a[2:, :][list(rows)]
    d = b[2:, :][list(rows)]
    return StateSpaceModel(A=a, B=b, C=c, D=d, sensors=sensors)
