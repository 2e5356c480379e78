"""The tyre-force recovery: the road from the force the tyre carries.

While the tyre touches the road its deflection carries the whole vertical load change of
the corner, so for any suspension, linear or not,

    kt (zr - zu) = ms zs'' + mu zu''      =>      zr = zu + a zs'' + b zu'',

with ``a = ms / kt`` and ``b = mu / kt`` (seconds squared). With both accelerometers the
road then needs only those two ratios and the wheel travel ``zu``, which comes from the
unsprung accelerometer by double integration.

A pure double integrator drifts without bound on noise and bias, so the integration is
*leaky*: ``zu`` is estimated as ``L(s) zu''`` with ``L(s) = 1 / (s + leak)^2``, a
critically damped pair of poles at ``-leak`` (1/s). ``leak = 0`` is the exact double
integral (offline only: every recovered road is high-passed anyway, and the high-pass's
four zeros at DC remove the drift of a finite record). A small ``leak`` costs some accuracy
in the lowest octave above the high-pass cutoff and keeps a stream bounded; it is the third
tunable parameter of the structure, beside ``a`` and ``b``.

The recovery is linear and time invariant from the measured accelerations
``r = [zs'', zu'']`` to the road, with transfer function ``[a, b + L(s)]``; the
integrator is simulated exactly for inputs linear between samples (first-order hold, as
every simulation of the project), from rest.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from road_env.lti import FOHSystem
from road_env.statespace import StateSpaceModel, quarter_car_model
from road_env.vehicle import QuarterCar

__all__ = ["DEFAULT_LEAK", "TyreForceRecovery", "leaky_integrator_matrices"]

#: Default leak rate of the double integration, 1/s: a 333 s time constant. The leaky
#: integral differs from the exact one by about ``2 leak / (2 pi f)``: 0.1 % at 1 Hz
#: (:meth:`TyreForceRecovery.integrator_response`); measured on noise-free drives it adds
#: 0.04 points to the 0.11 % floor, where 0.01 1/s adds 0.27 (and under 0.02 m/s^2 of
#: noise neither matters). The stream stays bounded: a bias ``c`` holds the integrated
#: wheel travel at ``c / leak^2``, which the high-pass removes.
DEFAULT_LEAK = 0.003


def leaky_integrator_matrices(leak: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of ``1 / (s + leak)^2`` with state ``[zu, zu']``, input ``zu''``.

    ``zu'' = u - 2 leak zu' - leak^2 zu``: at ``leak = 0`` the exact double integrator.
    """
    a = np.array([[0.0, 1.0], [-leak * leak, -2.0 * leak]])
    return a, np.array([0.0, 1.0]), np.array([[1.0, 0.0]])


@lru_cache(maxsize=64)
def _integrator(leak: float, fs: float) -> FOHSystem:
    a, b, c = leaky_integrator_matrices(leak)
    return FOHSystem(a, b, c, np.zeros(1), 1.0 / fs)


class TyreForceRecovery:
    """Road recovery ``zr = L(s) zu'' + a zs'' + b zu''`` from both accelerometers.

    Parameters
    ----------
    ratios : (float, float)
        ``(a, b) = (ms / kt, mu / kt)`` in s^2, positive and finite.
    leak : float
        Rate of the leaky double integration, 1/s, ``>= 0`` and finite (0: exact double
        integration, for offline use; a stream needs a positive leak to stay bounded).

    Raises
    ------
    ValueError
        If a ratio is not positive and finite, or ``leak`` is negative or not finite.

    Examples
    --------
    >>> from road_env import THESIS_CAR
    >>> recovery = TyreForceRecovery.from_car(THESIS_CAR)
    >>> recovery.a, recovery.b, recovery.leak
    (0.0033333333333333335, 0.0003333333333333333, 0.003)
    """

    sensors = "both"

    def __init__(self, ratios: tuple[float, float] | np.ndarray, leak: float = DEFAULT_LEAK
                 ) -> None:
        values = np.asarray(ratios, dtype=float).reshape(-1)
        if values.shape != (2,):
            raise ValueError(f"ratios must be two numbers (ms/kt, mu/kt), got {ratios!r}")
        for name, value in zip(("a = ms/kt", "b = mu/kt"), values.tolist(), strict=True):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"tyre-force ratio {name} must be positive and finite (s^2), "
                                 f"got {value!r}")
        leak = float(leak)
        if not (math.isfinite(leak) and leak >= 0):
            raise ValueError(f"leak must be >= 0 and finite (1/s), got {leak!r}")
        self.a, self.b = (float(v) for v in values)
        self.leak = leak

    @classmethod
    def from_car(cls, car: QuarterCar, leak: float = DEFAULT_LEAK) -> TyreForceRecovery:
        """The recovery with the ratios of ``car``: ``(ms / kt, mu / kt)``."""
        return cls((car.ms / car.kt, car.mu / car.kt), leak)

    @classmethod
    def from_parameters(cls, parameters: np.ndarray) -> TyreForceRecovery:
        """From the parameter vector ``[a, b, leak]`` (:attr:`parameters`)."""
        values = np.asarray(parameters, dtype=float).reshape(-1)
        if values.shape != (3,):
            raise ValueError(f"tyre-force parameters are [a, b, leak], got {values.tolist()}")
        return cls(values[:2], values[2])

    @property
    def ratios(self) -> tuple[float, float]:
        """``(a, b)`` in s^2."""
        return self.a, self.b

    @property
    def parameters(self) -> np.ndarray:
        """``[a, b, leak]``: the structure's tunable parameters, in vector order."""
        return np.array([self.a, self.b, self.leak])

    def __repr__(self) -> str:
        return f"TyreForceRecovery(ratios=({self.a!r}, {self.b!r}), leak={self.leak!r})"

    # -- time domain ---------------------------------------------------------------------
    def integrator(self, fs: float) -> FOHSystem:
        """The leaky double integrator from ``zu''`` to ``zu`` at sample rate ``fs`` (exact
        first-order hold; cached)."""
        fs = float(fs)
        if not (math.isfinite(fs) and fs > 0):
            raise ValueError(f"sample rate must be positive and finite, got {fs!r}")
        return _integrator(self.leak, fs)

    def recover(self, accels: np.ndarray, fs: float) -> np.ndarray:
        """Recovered road from both accelerometers, from rest.

        Parameters
        ----------
        accels : array_like
            ``(..., 2, n_samples)``: sprung then unsprung acceleration, m/s^2.
        fs : float
            Sample rate in Hz.

        Returns
        -------
        numpy.ndarray
            Recovered road elevation in metres, ``(..., n_samples)``. Not high-passed.

        Raises
        ------
        ValueError
            If ``accels`` does not have two channels on its second-last axis, holds a
            non-finite value, or ``fs`` is not positive.
        """
        accels = np.asarray(accels, dtype=float)
        if accels.ndim < 2 or accels.shape[-2] != 2 or accels.shape[-1] < 1:
            raise ValueError(f"accels must have shape (..., 2, n_samples) (sprung_accel, "
                             f"unsprung_accel): the tyre-force recovery needs both "
                             f"accelerometers, got {accels.shape}")
        if not np.all(np.isfinite(accels)):
            raise ValueError("accels must be finite (no NaN or inf accelerations)")
        unsprung = accels[..., 1, :]
        wheel = self.integrator(fs).simulate(unsprung)[..., 0, :]
        return wheel + self.a * accels[..., 0, :] + self.b * unsprung

    # -- frequency domain ----------------------------------------------------------------
    def integrator_response(self, frequencies_hz: np.ndarray) -> np.ndarray:
        """``s^2 L(s)`` at ``s = j 2 pi f``: the leaky integral over the exact one
        (1 at ``leak = 0``; ``1 - 2 leak / (j w)`` to first order)."""
        s = 2j * np.pi * np.asarray(frequencies_hz, dtype=float)
        return s * s / (s + self.leak) ** 2

    def transfer(self, frequencies_hz: np.ndarray) -> np.ndarray:
        """Accelerations-to-road transfer function ``[a, b + L(j w)]``, ``(n_freq, 2)``."""
        s = 2j * np.pi * np.asarray(frequencies_hz, dtype=float).reshape(-1)
        out = np.empty((s.size, 2), dtype=complex)
        out[:, 0] = self.a
        out[:, 1] = self.b + 1.0 / (s + self.leak) ** 2
        return out

    def noise_psd(self, frequencies_hz: np.ndarray, fs: float,
                  noise_std: tuple[float, float] | float) -> np.ndarray:
        """One-sided PSD of the recovered road's error from white accelerometer noise.

        Noise white per sample with standard deviation ``sigma`` has the flat one-sided
        density ``2 sigma^2 / fs`` up to Nyquist; the recovery scales the sprung channel's
        by ``|a|^2`` and the unsprung channel's by ``|b + L(j w)|^2`` (the leaky double
        integral, steep at low frequency). The channels' noises are independent, so the
        densities add. This is the floor no choice of ratios removes: in a band where the
        road's own density is far above it (the 1-20 Hz band of the judging drives), no
        linear filter after the recovery removes much of it either (a Wiener gain
        ``S / (S + N)`` is then close to 1; ``benchmarks/sprung_filter.py``).

        Parameters
        ----------
        frequencies_hz : array_like
            Frequencies in Hz, positive, up to ``fs / 2``.
        fs : float
            Sample rate in Hz.
        noise_std : float or (float, float)
            Noise standard deviation per sample, m/s^2, of (sprung, unsprung) or of both.

        Returns
        -------
        numpy.ndarray
            m^2/Hz, one value per frequency (before the high-pass every road gets).

        Raises
        ------
        ValueError
            If a frequency is not in ``(0, fs / 2]``, ``fs`` is not positive, or a noise
            level is negative or not finite.
        """
        fs = float(fs)
        if not (math.isfinite(fs) and fs > 0):
            raise ValueError(f"sample rate must be positive and finite, got {fs!r}")
        sigma = np.broadcast_to(np.asarray(noise_std, dtype=float), (2,))
        if not (np.all(np.isfinite(sigma)) and np.all(sigma >= 0)):
            raise ValueError(f"noise_std must be >= 0 and finite (m/s^2), got {noise_std!r}")
        freqs = np.asarray(frequencies_hz, dtype=float).reshape(-1)
        if not (np.all(np.isfinite(freqs)) and np.all(freqs > 0) and np.all(freqs <= fs / 2)):
            raise ValueError(f"frequencies_hz must be in (0, fs/2] = (0, {fs / 2:g}] Hz")
        gain = np.abs(self.transfer(freqs)) ** 2
        return gain @ (2.0 * sigma ** 2 / fs)

    def frequency_response(self, frequencies_hz: np.ndarray,
                           plant: StateSpaceModel | QuarterCar) -> np.ndarray:
        """Road-to-recovered-road response ``T(j 2 pi f)`` on a linear ``plant``.

        Parameters
        ----------
        frequencies_hz : array_like
            Frequencies in Hz, positive (``L`` has its poles at DC when ``leak = 0``).
        plant : StateSpaceModel or QuarterCar
            The vehicle that makes the measurements (sensor set ``"both"``).

        Returns
        -------
        numpy.ndarray
            Complex response, one value per frequency; 1 is perfect recovery (exactly 1
            on the car whose ratios these are, at ``leak = 0``).
        """
        if isinstance(plant, QuarterCar):
            plant = quarter_car_model(plant, "both")
        if plant.sensors != "both":
            raise ValueError(f"the tyre-force recovery needs sensor set 'both', the plant "
                             f"has {plant.sensors!r}")
        freqs = np.asarray(frequencies_hz, dtype=float).reshape(-1)
        if np.any(freqs <= 0) or not np.all(np.isfinite(freqs)):
            raise ValueError("frequencies_hz must be positive and finite")
        s = 2j * np.pi * freqs
        n = plant.n_states
        eye = np.eye(n)
        accel = np.array([(plant.C @ np.linalg.solve(si * eye - plant.A, plant.B)
                           + plant.D)[:, 0] for si in s])
        return np.sum(self.transfer(freqs) * accel, axis=1)
