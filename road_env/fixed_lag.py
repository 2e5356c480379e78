"""The fixed-lag Kalman smoother of the road: the third recovery structure.

The model is the Kalman baseline's (:mod:`road_env.kalman`): the quarter car augmented with
a road state shaped like the road's spectrum, ``zr' = -alpha zr + w`` (ISO 8608 waviness
2 above the corner ``alpha = 2 pi corner_hz``, white-noise intensity ``level`` in m^2/s),
accelerometers with white noise ``noise_std`` per sample, discretised exactly (Van Loan)
and run with the steady-state gains of the DARE. Unlike the baseline, its parameters are
not told by the scenario: they are *tuned*, like the observer's ``G`` and ``H``
(:class:`road_env.gains.KalmanBounds`), and it needs no class, speed or noise per drive.

The estimate of the road at sample ``j`` given the measurements up to ``j + L`` (the lag
``L = round(lag_s fs)`` samples) follows from the innovations form of the smoother. With
the steady-state predictor ``x_{k+1|k} = Phi (x_{k|k-1} + K e_k)``, innovations
``e_k = y_k - H x_{k|k-1}`` of covariance ``S``, prior covariance ``P`` and
``Phi_p = Phi (I - K H)``::

    zr_{j|j+L} = zr_{j|j-1} + sum_{m=0..L} c_m . e_{j+m},
    c_m = [P (Phi_p^T)^m H^T S^-1]_road

(``Cov(x_j, e_{j+m}) = P (Phi_p^T)^m H^T``). So the smoother is an LTI filter from the
measurements to the road delayed by ``L``: the predictor (``n + 1`` states) followed by an
FIR of ``L + 1`` taps on the innovations. As ``L`` grows the estimate becomes the RTS
smoother's (:meth:`road_env.kalman.KalmanRoadEstimator.smooth`), the error shrinking as
``Phi_p^L``.

Offline (:meth:`FixedLagSmoother.smooth`) the FIR is evaluated by two recursions, no
per-tap work: ``b_j = Phi_p^T b_{j+1} + H^T S^-1 e_j`` backward, then
``sum_{m=0..L} = p . b_j - p (Phi_p^T)^{L+1} b_{j+L+1}`` with ``p`` the road row of
``P``. At the end of a record the sum stops at the last sample: the smoother of all the
data there, as the streaming stage (:mod:`road_env.runtime.kalman_stage`) gives when the
stream finishes.

With ``rebound_compression`` other than 1 the smoother carries the damper's asymmetry: its
predictor is the switched one of :mod:`road_env.switched` (one steady-state predictor per
damper regime, chosen per sample from the predicted relative velocity), and the FIR on its
innovations keeps the taps of the linear-equivalent car (the mean damping): the exact
fixed-lag smoother of a switched model would need taps that depend on the regimes ahead.
It is then no longer LTI: :meth:`FixedLagSmoother.frequency_response` is the linear
equivalent's.

Only ``level / noise_std^2`` shapes the gains (scaling both covariances leaves them
unchanged): the two are kept as parameters because each has a physical meaning, and an
optimiser sees a ridge along which the penalty is constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from road_env.kalman import checked_measurements, road_model_design
from road_env.lti import DiscreteSystem, single_threaded_blas
from road_env.statespace import SensorSet, StateSpaceModel, quarter_car_model, sensor_names
from road_env.switched import damping_factors, run_switched
from road_env.vehicle import QuarterCar

__all__ = ["PARAMETER_NAMES", "FixedLagSmoother", "lag_samples"]

#: The structure's parameters in vector order (all positive).
PARAMETER_NAMES = ("corner_hz", "level", "noise_std", "lag_s")


def _simulate(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, u: np.ndarray
              ) -> np.ndarray:
    """One output of ``x[k+1] = a x[k] + b u[k]``, ``y = c x + d u`` from rest,
    ``(..., n_samples)`` (compiled where built: :meth:`road_env.lti.DiscreteSystem.simulate`)."""
    with single_threaded_blas():
        return DiscreteSystem(a, b, c, np.array([d])).simulate(u)[0][..., 0, :]


def lag_samples(lag_s: float, fs: float) -> int:
    """The lag in samples at ``fs``: ``round(lag_s * fs)``."""
    return round(float(lag_s) * float(fs))


@dataclass(frozen=True, eq=False)
class FixedLagSmoother:
    """Steady-state fixed-lag smoother of the road under a quarter car.

    Parameters
    ----------
    car : QuarterCar
        The model.
    sensors : {"sprung", "unsprung", "both"}
        Accelerometers.
    fs : float
        Sample rate, Hz.
    corner_hz : float
        Corner of the road state's shaping, Hz (the road process bandwidth).
    level : float
        Intensity of the white noise driving the road state, m^2/s.
    noise_std : float
        Accelerometer noise per sample, m/s^2.
    lag_s : float
        Lag, s (``round(lag_s * fs)`` samples, at least 0).
    rebound_compression : float
        The damper's rebound/compression ratio (default 1: the linear smoother); ``car.cs``
        is the mean of the two rates. Not a tuned parameter: the car's, as identified.

    Raises
    ------
    ValueError
        For a parameter that is not positive and finite (the lag may be 0), or a model
        (either damper regime) whose Riccati equation has no stabilising solution.
    """

    car: QuarterCar
    sensors: SensorSet
    fs: float
    corner_hz: float
    level: float
    noise_std: float
    lag_s: float
    rebound_compression: float = 1.0

    def __post_init__(self) -> None:
        for name in ("fs", "corner_hz", "level", "noise_std", "rebound_compression"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.number)) and math.isfinite(value)
                    and value > 0):
                raise ValueError(f"FixedLagSmoother: {name} must be positive and finite, "
                                 f"got {value!r}")
        lag = self.lag_s
        if not (isinstance(lag, (int, float, np.number)) and math.isfinite(lag) and lag >= 0):
            raise ValueError(f"FixedLagSmoother: lag_s must be >= 0 and finite, got {lag!r}")
        sensor_names(self.sensors)  # validates the set
        try:
            with single_threaded_blas():  # 5 x 5 matrices: BLAS threads cost more than they do
                design, _ = road_model_design(self.car, self.sensors,
                                              2.0 * math.pi * float(self.corner_hz),
                                              float(self.level), float(self.noise_std),
                                              float(self.fs))
        except (ValueError, RuntimeError, np.linalg.LinAlgError, FloatingPointError) as error:
            raise ValueError(f"FixedLagSmoother: no steady-state gains for corner_hz "
                             f"{self.corner_hz!r}, level {self.level!r}, noise_std "
                             f"{self.noise_std!r} ({error})") from None
        object.__setattr__(self, "design", design)
        regimes = None
        if self.is_switched:
            regimes = []
            for factor in damping_factors(self.rebound_compression):
                c = self.car
                car = QuarterCar(ms=c.ms, mu=c.mu, ks=c.ks, cs=c.cs * factor, kt=c.kt)
                try:
                    with single_threaded_blas():
                        regimes.append(road_model_design(
                            car, self.sensors, 2.0 * math.pi * float(self.corner_hz),
                            float(self.level), float(self.noise_std), float(self.fs))[0])
                except (ValueError, RuntimeError, np.linalg.LinAlgError,
                        FloatingPointError) as error:
                    raise ValueError(f"FixedLagSmoother: no steady-state gains for the damper "
                                     f"regime of {factor:.4g} cs (rebound_compression "
                                     f"{self.rebound_compression!r}; {error})") from None
        object.__setattr__(self, "regimes", regimes)

    @classmethod
    def from_parameters(cls, car: QuarterCar, sensors: SensorSet, fs: float,
                        parameters: np.ndarray, rebound_compression: float = 1.0
                        ) -> FixedLagSmoother:
        """The smoother of a parameter vector ``[corner_hz, level, noise_std, lag_s]``."""
        p = np.asarray(parameters, dtype=float).reshape(-1)
        if p.shape != (4,):
            raise ValueError(f"kalman parameters must be [corner_hz, level, noise_std, lag_s], "
                             f"got {p.tolist()}")
        return cls(car, sensors, float(fs), *(float(v) for v in p),
                   rebound_compression=float(rebound_compression))

    @property
    def is_switched(self) -> bool:
        """Whether the predictor switches between damper regimes (ratio other than 1)."""
        return float(self.rebound_compression) != 1.0

    @cached_property
    def switched_predictor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(a, b, h)``, ``(2, n, n)``, ``(2, n, m)`` and ``(2, m, n)``: the predictor
        ``A_p = Phi (I - K H)``, ``B_p = Phi K`` and the measurement rows ``H`` of each damper
        regime (compression, rebound); both the linear one when :attr:`is_switched` is
        False."""
        designs = self.regimes if self.is_switched else [self.design, self.design]
        a, b, h = [], [], []
        for d in designs:
            n = d.phi.shape[0]
            a.append(d.phi @ (np.eye(n) - d.gain @ d.h))
            b.append(d.phi @ d.gain)
            h.append(d.h)
        return np.array(a), np.array(b), np.array(h)

    @property
    def parameters(self) -> np.ndarray:
        """``[corner_hz, level, noise_std, lag_s]``."""
        return np.array([self.corner_hz, self.level, self.noise_std, self.lag_s])

    @property
    def lag_samples(self) -> int:
        """The lag ``L`` in samples."""
        return lag_samples(self.lag_s, self.fs)

    # -- the LTI form ----------------------------------------------------------------------
    @cached_property
    def predictor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A_p, B_p, H)``: ``x_{k+1|k} = A_p x_{k|k-1} + B_p y_k`` (``A_p = Phi (I - K H)``,
        ``B_p = Phi K``) and the innovation ``e_k = y_k - H x_{k|k-1}``."""
        d = self.design
        n = d.phi.shape[0]
        a_p = d.phi @ (np.eye(n) - d.gain @ d.h)
        return a_p, d.phi @ d.gain, d.h

    @cached_property
    def innovation_gain(self) -> np.ndarray:
        """``H^T S^-1``, ``(n, m)``: what each innovation adds to the backward sum."""
        d = self.design
        s = d.h @ d.p_pred @ d.h.T + d.r
        return np.linalg.solve(s, d.h).T

    @cached_property
    def taps(self) -> np.ndarray:
        """``c_m`` for ``m = 0..L``, ``(m_sensors, L + 1)``: the innovations' FIR."""
        a_p = self.predictor[0]
        row = self.design.p_pred[-1]
        out = np.empty((self.design.h.shape[0], self.lag_samples + 1))
        v = self.innovation_gain
        for m in range(self.lag_samples + 1):
            out[:, m] = row @ v
            v = a_p.T @ v
        return out

    @property
    def spectral_radius(self) -> float:
        """Largest pole radius of the predictor (below 1: the DARE's solution is stabilising)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.predictor[0]))))

    # -- offline ---------------------------------------------------------------------------
    def _check(self, measured: np.ndarray) -> np.ndarray:
        return checked_measurements(measured, self.design.h.shape[0], self.sensors)

    def innovations(self, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The predictor from rest: innovations ``(..., n_sensors, n_samples)`` and the
        predicted road ``zr_{k|k-1}`` ``(..., n_samples)``."""
        measured = self._check(measured)
        if self.is_switched:
            return self._switched_innovations(measured)
        a_p, b_p, h = self.predictor
        n, m = a_p.shape[0], h.shape[0]
        rows = [*(-h), np.eye(n)[-1]]  # outputs: -H x (then + y), the road state
        e = measured.copy()
        road = np.zeros(measured.shape[:-2] + measured.shape[-1:])
        # One single-input, single-output system per accelerometer and output
        # (superposition): the compiled recursion runs those.
        for ch in range(m):
            u = np.ascontiguousarray(measured[..., ch, :])
            for out, row in enumerate(rows):
                y = _simulate(a_p, b_p[:, ch], row, 0.0, u)
                if out < m:
                    e[..., out, :] += y
                else:
                    road += y
        return e, road

    def _switched_innovations(self, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`innovations` of the switched predictor (a per-sample loop)."""
        a, b, h = self.switched_predictor
        lead = measured.shape[:-2]
        flat = measured.reshape((-1, *measured.shape[-2:]))
        e, road, _ = run_switched(a, b, h, flat.transpose(0, 2, 1),
                                  np.zeros((flat.shape[0], a.shape[1])))
        return (e.transpose(0, 2, 1).reshape(measured.shape),
                road.reshape(lead + measured.shape[-1:]))

    def smooth(self, measured: np.ndarray) -> np.ndarray:
        """Fixed-lag road estimates ``zr_{j|min(j+L, N-1)}``, ``(..., n_samples)`` m.

        Parameters
        ----------
        measured : numpy.ndarray
            Accelerations ``(..., n_sensors, n_samples)`` m/s^2 from rest on a road that
            starts at zero, sensors in :func:`road_env.sensor_names` order.

        Returns
        -------
        numpy.ndarray
            Output ``j`` is the estimate of road sample ``j`` (the lag removed).
        """
        e, road = self.innovations(measured)
        return road + self.innovation_sum(e)

    def innovation_sum(self, e: np.ndarray) -> np.ndarray:
        """``sum_{m=0..min(L, N-1-j)} c_m . e_{j+m}`` for every ``j``, by the backward
        recursion (two outputs: ``p . b_j`` and ``p (Phi_p^T)^{L+1} . b_j``)."""
        a_p = self.predictor[0]
        g = self.innovation_gain
        row = self.design.p_pred[-1]
        lag = self.lag_samples
        far = row @ np.linalg.matrix_power(a_p.T, lag + 1)
        near = np.zeros(e.shape[:-2] + e.shape[-1:])
        tail = np.zeros_like(near)
        # In reversed time the state is b_{j+1}: b_j = A_p^T b_{j+1} + g e_j is the output.
        for ch in range(g.shape[1]):
            u = np.ascontiguousarray(e[..., ch, ::-1])
            near += _simulate(a_p.T, g[:, ch], row @ a_p.T, row @ g[:, ch], u)[..., ::-1]
            tail += _simulate(a_p.T, g[:, ch], far @ a_p.T, far @ g[:, ch], u)[..., ::-1]
        if lag + 1 < e.shape[-1]:
            near[..., :-(lag + 1)] -= tail[..., lag + 1:]
        return near

    # -- frequency domain ------------------------------------------------------------------
    def frequency_response(self, frequencies_hz: np.ndarray,
                           plant: StateSpaceModel | QuarterCar | None = None) -> np.ndarray:
        """Road-to-estimated-road response (the lag removed) on a linear ``plant``
        (of the linear-equivalent smoother when :attr:`is_switched`).

        ``plant`` (the smoother's own car by default) makes the accelerations, taken in
        continuous time at ``j 2 pi f``; the smoother's discrete response is taken at
        ``z = exp(j 2 pi f / fs)``. 1 is perfect recovery.
        """
        if plant is None or isinstance(plant, QuarterCar):
            plant = quarter_car_model(self.car if plant is None else plant, self.sensors)
        freqs = np.asarray(frequencies_hz, dtype=float).reshape(-1)
        if np.any(freqs <= 0) or not np.all(np.isfinite(freqs)):
            raise ValueError("frequencies_hz must be positive and finite")
        a_p, b_p, h = self.predictor
        n = a_p.shape[0]
        eye, eye_car = np.eye(n), np.eye(plant.n_states)
        taps = self.taps
        powers = np.arange(taps.shape[1])
        out = np.empty(freqs.size, dtype=complex)
        for i, f in enumerate(freqs):
            accel = (plant.C @ np.linalg.solve(2j * np.pi * f * eye_car - plant.A, plant.B)
                     + plant.D)[:, 0]  # (m,)
            z = np.exp(2j * np.pi * f / self.fs)
            state = np.linalg.solve(z * eye - a_p, b_p @ accel)  # x_{k|k-1} per unit road
            innovation = accel - h @ state
            advance = taps @ z ** powers  # sum_m c_m z^m, (m,)
            out[i] = state[-1] + advance @ innovation
        return out
