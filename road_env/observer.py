"""The recovery observer: the vehicle model run in closed loop with the measurements.

The observer treats the road ``u`` as a state that drifts back to zero at rate ``G`` and is
pushed by the difference between the measured accelerations ``r`` and the model's ``y``:

    x' = A x + B u
    u' = -G u + H (r - y),      y = C x + D u

so the combined model, with input ``r`` and output ``u`` (the recovered road), is

    [x']   [  A        B     ] [x]   [0]
    [u'] = [ -H C   -G - H D ] [u] + [H] r.

``G`` is in 1/s (``G = 2`` is a 0.5 s time constant); ``H`` has one gain per accelerometer.
With ``+G`` (as printed in the source, whose minus signs were lost) the loop is unstable
for every ``H``.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from road_env.lti import FOHSystem
from road_env.statespace import StateSpaceModel

if TYPE_CHECKING:
    import control

__all__ = ["RecoveryObserver"]


class RecoveryObserver:
    """Road-recovery observer for a vehicle model and gains ``(G, H)``.

    Parameters
    ----------
    model : StateSpaceModel
        The vehicle model the observer runs (usually the nominal car).
    G : float
        Forgetting rate of the road state in 1/s, positive and finite.
    H : array_like
        One gain per accelerometer of ``model.sensors``, finite.

    Raises
    ------
    ValueError
        If ``G`` is not positive and finite, or ``H`` has the wrong length or a non-finite
        entry.
    """

    def __init__(self, model: StateSpaceModel, G: float, H: np.ndarray | list[float]) -> None:
        g = float(G)
        if not (np.isfinite(g) and g > 0):
            raise ValueError(f"G must be positive and finite (1/s), got {G!r}")
        h = np.asarray(H, dtype=float).reshape(-1)
        if h.shape != (model.n_outputs,):
            raise ValueError(
                f"H must have {model.n_outputs} gain(s) for sensor set {model.sensors!r}, "
                f"got {h.size}")
        if not np.all(np.isfinite(h)):
            raise ValueError(f"H must be finite, got {h.tolist()}")
        self.model = model
        self.G = g
        self.H = h
        self._simulators: dict[float, FOHSystem] = {}

    # -- the combined model --------------------------------------------------------------
    @cached_property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of the combined model from measurements to recovered road."""
        m = self.model
        n = m.n_states
        a = np.empty((n + 1, n + 1))
        a[:n, :n] = m.A
        a[:n, n:] = m.B
        a[n, :n] = -self.H @ m.C
        a[n, n] = -self.G - self.H @ m.D[:, 0]
        b = np.zeros((n + 1, m.n_outputs))
        b[n] = self.H
        c = np.zeros((1, m.n_states + 1))
        c[0, -1] = 1.0
        return a, b, c, np.zeros((1, m.n_outputs))

    def to_control(self) -> control.StateSpace:
        """The combined model as a :class:`control.StateSpace` (input ``r``, output ``u``)."""
        import control  # here, not at module import: it pulls in matplotlib (0.4 s)

        return control.ss(*self.matrices)

    @cached_property
    def poles(self) -> np.ndarray:
        """Poles of the combined model (rad/s), sorted by real part, largest first."""
        poles = np.linalg.eigvals(self.matrices[0])
        return poles[np.argsort(-poles.real)]

    @property
    def stability_margin(self) -> float:
        """``-max Re(pole)`` in 1/s: positive when stable, the decay rate of the slowest mode."""
        return float(-self.poles[0].real)

    @property
    def is_stable(self) -> bool:
        """Whether every pole lies strictly in the left half-plane."""
        return self.stability_margin > 0.0

    # -- frequency domain ----------------------------------------------------------------
    def frequency_response(self, frequencies_hz: np.ndarray,
                           plant: StateSpaceModel | None = None) -> np.ndarray:
        """Road-to-recovered-road frequency response ``T(j 2 pi f)``.

        Parameters
        ----------
        frequencies_hz : array_like
            Frequencies in Hz.
        plant : StateSpaceModel, optional
            The vehicle that makes the measurements; the observer's own model by default.
            Its sensor set must match.

        Returns
        -------
        numpy.ndarray
            Complex response, one value per frequency. 1 is perfect recovery.
        """
        plant = self.model if plant is None else plant
        if plant.sensors != self.model.sensors:
            raise ValueError(
                f"plant sensor set {plant.sensors!r} differs from the observer's "
                f"{self.model.sensors!r}")
        s_values = 2j * np.pi * np.asarray(frequencies_hz, dtype=float).reshape(-1)
        a, b, c, _ = self.matrices
        out = np.empty(s_values.shape, dtype=complex)
        n_p, n_o = plant.n_states, a.shape[0]
        for i, s in enumerate(s_values):
            p = plant.C @ np.linalg.solve(s * np.eye(n_p) - plant.A, plant.B) + plant.D
            t = c @ np.linalg.solve(s * np.eye(n_o) - a, b)
            out[i] = (t @ p).item()
        return out

    # -- time domain ---------------------------------------------------------------------
    def simulator(self, fs: float) -> FOHSystem:
        """Fast exact simulator from ``q = H r`` to the recovered road at sample rate ``fs``.

        The measurements enter only through the scalar ``H r``, so the observer is a
        single-input system however many accelerometers there are.

        Raises
        ------
        ValueError
            If the observer is unstable: its response grows without bound.
        """
        fs = float(fs)
        if fs not in self._simulators:
            if not self.is_stable:
                raise ValueError(
                    f"observer with G={self.G}, H={self.H.tolist()} is unstable "
                    f"(margin {self.stability_margin:.3g} 1/s); it cannot be simulated")
            a, _, c, _ = self.matrices
            b = np.zeros(a.shape[0])
            b[-1] = 1.0
            self._simulators[fs] = FOHSystem(a, b, c, np.zeros(1), 1.0 / fs)
        return self._simulators[fs]

    def recover(self, measured: np.ndarray, fs: float) -> np.ndarray:
        """Recovered road from measured accelerations, from rest.

        Parameters
        ----------
        measured : numpy.ndarray
            Accelerations, shape ``(..., n_sensors, n_samples)``, in the model's sensor order.
        fs : float
            Sample rate in Hz.

        Returns
        -------
        numpy.ndarray
            Recovered road elevation in metres, shape ``(..., n_samples)``. Not high-passed.
        """
        measured = np.asarray(measured, dtype=float)
        if measured.ndim < 2 or measured.shape[-2] != self.model.n_outputs:
            raise ValueError(
                f"measured must have shape (..., {self.model.n_outputs}, n_samples) for "
                f"sensor set {self.model.sensors!r}, got {measured.shape}")
        return self.simulator(fs).simulate(self.combine(measured))[..., 0, :]

    def combine(self, measured: np.ndarray) -> np.ndarray:
        """``H r``: the one signal through which the measurements drive the observer."""
        return self.H @ measured
