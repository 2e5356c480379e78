"""Penalties that score observer gains: lower is better.

* :class:`TimeDomainPenalty`: recover a set of randomised roads from their measured
  accelerations and compare, after the same zero-phase high-pass, with the true roads.
* :class:`FrequencyDomainPenalty`: the source's ``sum (f_desired - f_simulated)^2`` on the
  Bode plot of the road-to-recovered-road transfer function.

Unstable gains get :data:`UNSTABLE_PENALTY`, a large finite number, and a flag, never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import scipy.linalg.blas
import scipy.signal

from road_env import interleaved
from road_env.filters import HighPass
from road_env.lti import (
    GRANULE,
    DiscreteSystem,
    Workspace,
    free_response,
    single_threaded_blas,
)
from road_env.observer import RecoveryObserver
from road_env.scenarios import RoadSet
from road_env.statespace import SensorSet, quarter_car_model
from road_env.vehicle import QuarterCar

__all__ = [
    "DEFAULT_FREQUENCIES_HZ",
    "UNSTABLE_PENALTY",
    "FrequencyDomainPenalty",
    "PenaltyResult",
    "TimeDomainPenalty",
    "scored_road_set",
    "scored_window",
]

#: Penalty of gains that make the observer unstable. A relative error of 1 is "recovered
#: nothing", so this is worse than any stable observer that is not absurd.
UNSTABLE_PENALTY = 1.0e3

#: Default frequencies of the frequency-domain penalty, Hz: near the thesis car's body
#: bounce (0.9 Hz), between the modes, and near its wheel hop (9.2 Hz).
DEFAULT_FREQUENCIES_HZ = (1.0, 3.0, 10.0)


@dataclass(frozen=True)
class PenaltyResult:
    """Score of one candidate ``(G, H)`` on a road set.

    Attributes
    ----------
    penalty : float
        Mean over roads of the relative squared error; :data:`UNSTABLE_PENALTY` if unstable.
    per_road : numpy.ndarray
        Relative squared error of each road (NaN-free; ``UNSTABLE_PENALTY`` if unstable).
    relative_rms : float
        Mean over roads of the relative RMS error, ``sqrt`` of ``per_road``.
    stable : bool
        Whether the observer is stable.
    stability_margin : float
        ``-max Re(pole)`` of the observer in 1/s.
    """

    penalty: float
    per_road: np.ndarray
    relative_rms: float
    stable: bool
    stability_margin: float


def checked_frequencies(frequencies_hz: tuple[float, ...]) -> np.ndarray:
    """``frequencies_hz`` as a flat float array, refused unless non-empty, finite and
    positive."""
    freqs = np.asarray(frequencies_hz, dtype=float).reshape(-1)
    if freqs.size == 0 or not np.all(np.isfinite(freqs)) or np.any(freqs <= 0):
        raise ValueError(f"frequencies_hz must be positive and finite, got {frequencies_hz!r}")
    return freqs


def check_backend(backend: str) -> None:
    """Refuse a ``backend`` other than ``"auto"``, ``"compiled"`` or ``"numpy"``, and
    ``"compiled"`` where the extension was not built."""
    if backend not in ("auto", "compiled", "numpy"):
        raise ValueError(f"backend must be 'auto', 'compiled' or 'numpy', got {backend!r}")
    if backend == "compiled" and not interleaved.AVAILABLE:
        raise RuntimeError("backend='compiled' but road_env._recursion was not built "
                           "(it needs a C compiler at install)")


def scored_road_set(road_set: RoadSet) -> RoadSet:
    """The road set as the time-domain penalties score it: a whole number of
    :data:`road_env.lti.GRANULE` samples (the last ``n_samples % 256`` dropped)."""
    n_used = road_set.n_samples - road_set.n_samples % GRANULE
    if n_used < road_set.n_samples:
        road_set = replace(road_set, road=road_set.road[:, :n_used],
                           measured=road_set.measured[..., :n_used])
    return road_set


def scored_window(road_set: RoadSet, transient_s: float, tail_s: float) -> slice:
    """Samples scored: after ``transient_s`` and before the last ``tail_s`` seconds.

    Raises
    ------
    ValueError
        If the window leaves fewer than two samples.
    """
    fs = road_set.fs
    start = round(transient_s * fs)
    stop = road_set.n_samples - round(tail_s * fs)
    if not (transient_s >= 0 and tail_s >= 0 and stop - start >= 2):
        raise ValueError(f"transient_s={transient_s} and tail_s={tail_s} leave no samples "
                         f"of a {road_set.n_samples / fs:.3g} s drive to score")
    return slice(start, stop)


class TimeDomainPenalty:
    """Time-domain penalty of observer gains over a fixed road set.

    For each road, the error is ``sum (hp(recovered) - hp(true))^2 / sum hp(true)^2`` over
    the samples after ``transient_s`` and before the last ``tail_s``, where ``hp`` is the
    zero-phase high-pass (:meth:`HighPass.zero_phase`); the penalty is its mean over roads.

    The measurements and the true roads are filtered once (the forward half of the
    high-pass commutes with the observer). Each candidate then costs one matrix
    exponential, one forward recursion of the observer over all roads and one backward
    recursion of the high-pass on the error, in buffers kept from call to call: compiled
    (:mod:`road_env.interleaved`) where the extension was built, else numpy block
    recursions (:mod:`road_env.lti`). Against ``control.forced_response`` and
    ``sosfiltfilt``, the error signal agrees to about 1e-12 of the peak (compiled) and
    1e-11 (numpy: the block recursion loses digits on the high-pass, whose poles sit
    near z = 1); ``benchmarks/bench_penalty.py`` measures both.

    Parameters
    ----------
    road_set : RoadSet
        Roads and their measured accelerations. Drives are scored on a whole number of
        :data:`road_env.lti.GRANULE` (256) samples: the last ``n_samples % 256`` samples
        are dropped; :attr:`road_set` is what is scored.
    car : QuarterCar
        The model inside the observer (the nominal car; the road set's true cars differ).
    highpass : HighPass
        Filter that removes what no accelerometer sees.
    transient_s, tail_s : float
        Seconds skipped at the start (observer and filter start-up) and at the end.
    backend : {"auto", "compiled", "numpy"}
        The recursions: compiled, numpy block recursions, or compiled where available
        (the default).

    Raises
    ------
    ValueError
        If the window leaves no samples, a road is flat after the high-pass, or
        ``backend`` is unknown.
    RuntimeError
        If ``backend="compiled"`` and the extension was not built.

    Notes
    -----
    An instance keeps scratch buffers: use one instance per thread.
    """

    def __init__(self, road_set: RoadSet, car: QuarterCar, *, highpass: HighPass | None = None,
                 transient_s: float = 2.0, tail_s: float = 0.5,
                 backend: Literal["auto", "compiled", "numpy"] = "auto") -> None:
        check_backend(backend)
        road_set = scored_road_set(road_set)
        self.road_set = road_set
        self.model = quarter_car_model(car, road_set.sensors)
        self.highpass = HighPass() if highpass is None else highpass
        fs = road_set.fs
        self.window = scored_window(road_set, transient_s, tail_s)
        self._filter = DiscreteSystem.from_sos(self.highpass.sos(fs))
        fits = (self.model.n_states + 1 <= interleaved.MAX_STATES
                and self._filter.n_states <= interleaved.MAX_STATES)
        if backend == "compiled" and not fits:
            raise ValueError(f"backend='compiled' runs at most {interleaved.MAX_STATES} "
                             f"states; this filter has {self._filter.n_states}")
        self.backend = ("compiled" if backend == "compiled"
                        or (backend == "auto" and interleaved.AVAILABLE and fits) else "numpy")
        road = road_set.road
        true_hp = self.highpass.zero_phase(road, fs)
        self.true_power = np.sum(true_hp[:, self.window] ** 2, axis=-1)
        if np.any(self.true_power <= 0):
            raise ValueError("a road of the set is flat after the high-pass; it cannot be scored")
        self._work = Workspace()
        # The forward pass of the high-pass commutes with the observer (both linear, time-
        # invariant, from rest), so it is applied once, here, to the measurements: then
        # each candidate runs only the observer forward. The true roads' forward pass
        # starts from the steady state of their first sample, as sosfiltfilt's does.
        # Sample by sample, not by the block recursion: for a high-pass with poles this near
        # z = 1 that loses digits (the error signal to 1e-10 of the peak, against 1e-12,
        # measured against long-double sosfilt).
        measured = np.ascontiguousarray(road_set.measured.transpose(1, 0, 2))
        self._first_measured = np.ascontiguousarray(measured[:, :, 0])  # (sensors, roads)
        if self.backend == "compiled":
            # Interleaved, eight roads a group, as the compiled recursion reads them, and
            # filtered by it (the measurements to 2e-14 of the peak, sosfilt to 2e-13).
            lanes = [interleaved.interleave(sensor) for sensor in measured]
            for sensor in lanes:
                state = np.zeros((sensor.shape[0], self._filter.n_states, interleaved.LANES))
                interleaved.run(self._filter, sensor, state, sensor)
            self._measured_lanes = np.ascontiguousarray(np.stack(lanes, axis=2))
            self._true_lanes = interleaved.interleave(road)
            true_start = self._filter.steady_state(road[:, 0])  # (roads, filter states)
            interleaved.run(self._filter, self._true_lanes,
                            interleaved.interleave_states(true_start), self._true_lanes)
        else:
            # scipy's sosfilt. Sensor-major, so that H r is one matrix-vector product into
            # the buffer the recursions then work in, in place.
            sos = self.highpass.sos(fs)
            self._measured_forward = scipy.signal.sosfilt(sos, measured, axis=-1)
            zi = scipy.signal.sosfilt_zi(sos)[:, None, :] * road[None, :, :1]
            self._true_forward = scipy.signal.sosfilt(sos, road, axis=-1, zi=zi)[0]

    def observer(self, G: float, H: np.ndarray) -> RecoveryObserver:
        """The observer these gains make, on this penalty's model."""
        return RecoveryObserver(self.model, G, H)

    def recover(self, G: float, H: np.ndarray) -> np.ndarray:
        """Raw recovered roads ``(n_roads, n_samples)`` (not high-passed)."""
        return self.observer(G, H).recover(self.road_set.measured, self.road_set.fs)

    def error(self, G: float, H: np.ndarray) -> np.ndarray:
        """``hp(recovered) - hp(true)`` for every road, ``(n_roads, n_samples)``."""
        observer = self.observer(G, H)
        with single_threaded_blas():
            if self.backend == "compiled":
                return interleaved.deinterleave(self._error_lanes(observer),
                                                self.road_set.n_roads)
            return self._error(observer).copy()

    def _error(self, observer: RecoveryObserver) -> np.ndarray:
        """``hp(recovered) - hp(true)``, ``(n_roads, n_samples)``, in this penalty's buffer.

        Overwritten by the next call; copy it to keep it.
        """
        shape = self.road_set.road.shape
        # All the small set-up first, the passes over the roads after: one pass evicts
        # the caches that small products live on (each then costs several times more).
        discrete, free, first_q = self._start_correction(observer)
        kernel = discrete.kernel
        kernel.matrices(reverse=False)
        signal = self._work.get("signal", shape)
        np.matmul(observer.H, self._measured_forward.reshape(len(observer.H), -1),
                  out=signal.reshape(-1))
        kernel.run_rows(signal, np.zeros((shape[0], discrete.n_states)), self._work,
                        destroy_input=True)
        scipy.linalg.blas.dger(-1.0, free, first_q, a=signal.T, overwrite_a=True)
        # The backward pass, by linearity on the difference of the two forward passes, from
        # the steady state of its first sample (the last in time).
        signal -= self._true_forward
        state = self._filter.steady_state(signal[:, -1])
        self._filter.kernel.run_rows(signal, state, self._work, reverse=True,
                                     destroy_input=True)
        return signal

    def _start_correction(self, observer: RecoveryObserver
                          ) -> tuple[DiscreteSystem, np.ndarray, np.ndarray]:
        """The observer's discrete system and what its start adds to the forward pass.

        ``hp_forward(recovered) = observer(hp_forward(q))`` from rest, plus the forward-
        filtered free response of the observer's start: ``xi[0] = -Bd1 q[0]`` on every road
        (``q = H r``), a multiple ``q[0]`` of one sequence ``g = hp_forward(C A^k Bd1)``
        (``forced_response`` starts from the physical state 0, the recursion runs on
        ``xi = x - Bd1 q``). The recovered road itself starts at exactly 0, so its forward
        high-pass starts from the zero state.

        Returns
        -------
        discrete : DiscreteSystem
            The observer at the road set's sample rate.
        g : numpy.ndarray
            ``(n_samples,)``, the sequence subtracted, in this penalty's workspace.
        first_q : numpy.ndarray
            ``(n_roads,)``: ``q[0]`` of each road, its multiple.
        """
        observer_system = observer.simulator(self.road_set.fs)
        discrete = observer_system.discrete
        chain = discrete.then(self._filter)
        start = np.concatenate([observer_system.bd1, np.zeros(self._filter.n_states)])
        g = free_response(chain, start, self.road_set.n_samples, self._work)
        return discrete, g, observer.H @ self._first_measured

    def _error_lanes(self, observer: RecoveryObserver, squares: np.ndarray | None = None
                     ) -> np.ndarray:
        """:meth:`_error` by the compiled recursion, ``(n_groups, n_samples, LANES)``.

        The same steps in two passes: the observer forward on the forward-filtered
        measurements, less the start correction and the forward-filtered true roads; then
        the high-pass backward, summing the squares over :attr:`window` into ``squares``
        ``(n_groups, LANES)`` if given. Overwritten by the next call.
        """
        discrete, free, first_q = self._start_correction(observer)
        groups = self._true_lanes.shape[0]
        scale = np.zeros((groups, interleaved.LANES))  # first_q, the padding roads 0
        scale.reshape(-1)[:first_q.size] = first_q
        signal = self._work.get("lanes", self._true_lanes.shape)
        state = np.zeros((groups, discrete.n_states, interleaved.LANES))
        interleaved.run(discrete, self._measured_lanes, state, signal, weights=observer.H,
                        subtract=self._true_lanes, profile=free, scale=scale)
        state = self._filter.steady_state(signal[:, -1, :]).transpose(0, 2, 1).copy()
        interleaved.run(self._filter, signal, state, signal, reverse=True, squares=squares,
                        window=(self.window.start, self.window.stop))
        return signal

    def evaluate(self, G: float, H: np.ndarray) -> PenaltyResult:
        """Score one candidate.

        Parameters
        ----------
        G : float
            Forgetting rate, 1/s.
        H : array_like
            One gain per accelerometer.
        """
        observer = self.observer(G, H)
        with single_threaded_blas():
            margin = observer.stability_margin
            if not observer.is_stable:
                per_road = np.full(self.road_set.n_roads, UNSTABLE_PENALTY)
                return PenaltyResult(UNSTABLE_PENALTY, per_road,
                                     float(np.sqrt(UNSTABLE_PENALTY)), False, margin)
            if self.backend == "compiled":
                squares = np.empty((self._true_lanes.shape[0], interleaved.LANES))
                self._error_lanes(observer, squares)
                per_road = squares.reshape(-1)[:self.road_set.n_roads] / self.true_power
            else:
                error = self._error(observer)[:, self.window]
                # Row by row: each a contiguous dot product, where einsum strides over all.
                per_road = np.array([np.dot(row, row) for row in error]) / self.true_power
        # A barely stable observer can still produce an absurd error; cap, never NaN
        # (fmin takes the cap where the error is NaN, and caps inf).
        per_road = np.fmin(per_road, UNSTABLE_PENALTY)
        return PenaltyResult(float(np.mean(per_road)), per_road,
                             float(np.mean(np.sqrt(per_road))), True, margin)

    def __call__(self, G: float, H: np.ndarray) -> float:
        return self.evaluate(G, H).penalty

    def batch(self, gains: np.ndarray) -> np.ndarray:
        """Penalties of a population of candidates on the same roads.

        Parameters
        ----------
        gains : array_like
            ``(n_candidates, 1 + n_sensors)``: ``G`` then ``H`` in each row.

        Returns
        -------
        numpy.ndarray
            ``(n_candidates,)`` penalties.
        """
        gains = np.asarray(gains, dtype=float)
        width = 1 + self.model.n_outputs
        if gains.ndim != 2 or gains.shape[1] != width:
            raise ValueError(f"gains must have shape (n_candidates, {width}) (G then H for "
                             f"sensor set {self.model.sensors!r}), got {gains.shape}")
        return np.array([self.evaluate(row[0], row[1:]).penalty for row in gains])


class FrequencyDomainPenalty:
    """The source's frequency-domain penalty.

    ``sum_f |1 - T(j 2 pi f)|^2`` over chosen frequencies, with ``T`` the road-to-recovered-
    road transfer function of the observer on the nominal car (desired: magnitude 1 and
    phase 0). With ``use_phase=False`` only the magnitude counts: ``sum_f (1 - |T|)^2``.

    Parameters
    ----------
    car : QuarterCar
        Observer model (and plant, unless ``plant_car`` is given).
    sensors : {"sprung", "unsprung", "both"}
        Accelerometers.
    frequencies_hz : sequence of float
        Where to compare, Hz. Default :data:`DEFAULT_FREQUENCIES_HZ`.
    use_phase : bool
        Whether the phase counts.
    plant_car : QuarterCar, optional
        A car other than the model that makes the measurements.
    """

    def __init__(self, car: QuarterCar, sensors: SensorSet = "both",
                 frequencies_hz: tuple[float, ...] = DEFAULT_FREQUENCIES_HZ,
                 use_phase: bool = True, plant_car: QuarterCar | None = None) -> None:
        freqs = checked_frequencies(frequencies_hz)
        self.model = quarter_car_model(car, sensors)
        self.plant = self.model if plant_car is None else quarter_car_model(plant_car, sensors)
        self.frequencies_hz = freqs
        self.use_phase = bool(use_phase)

    def response(self, G: float, H: np.ndarray) -> np.ndarray:
        """``T(j 2 pi f)`` at the penalty's frequencies."""
        return RecoveryObserver(self.model, G, H).frequency_response(self.frequencies_hz,
                                                                     self.plant)

    def __call__(self, G: float, H: np.ndarray) -> float:
        observer = RecoveryObserver(self.model, G, H)
        if not observer.is_stable:
            return UNSTABLE_PENALTY
        t = observer.frequency_response(self.frequencies_hz, self.plant)
        if self.use_phase:
            return float(np.sum(np.abs(1.0 - t) ** 2))
        return float(np.sum((1.0 - np.abs(t)) ** 2))
