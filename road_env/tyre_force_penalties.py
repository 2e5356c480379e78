"""Penalties that score tyre-force parameters ``[a, b, leak]``: lower is better.

The same two kinds as for the observer (:mod:`road_env.penalties`), on the same road sets,
windows and high-pass, so both structures are ranked on one scale:

* :class:`TyreForcePenalty`: recover the roads of a road set and compare, after the same
  zero-phase high-pass, with the true roads;
* :class:`TyreForceFrequencyPenalty`: ``sum (1 - T(j 2 pi f))^2`` with ``T`` the
  road-to-recovered-road response on a linear car.

The recovery has no feedback, so every parameter vector is stable; ``stability_margin``
reports the leak rate (the decay rate of the integrator's double pole).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Literal

import numpy as np

from road_env import interleaved
from road_env.filters import HighPass
from road_env.lti import DiscreteSystem, Workspace, single_threaded_blas
from road_env.penalties import (
    DEFAULT_FREQUENCIES_HZ,
    UNSTABLE_PENALTY,
    PenaltyResult,
    check_backend,
    checked_frequencies,
    scored_road_set,
    scored_window,
)
from road_env.scenarios import RoadSet
from road_env.statespace import quarter_car_model
from road_env.tyre_force import TyreForceRecovery
from road_env.vehicle import QuarterCar

__all__ = ["TyreForceFrequencyPenalty", "TyreForcePenalty"]

#: Leak rates whose integrated roads are kept (an optimiser that moves only ``a`` and
#: ``b`` then pays one quadratic form per candidate).
_LEAK_CACHE = 16


class TyreForcePenalty:
    """Time-domain penalty of tyre-force parameters over a fixed road set.

    For each road, the error is ``sum (hp(recovered) - hp(true))^2 / sum hp(true)^2`` over
    the window of :class:`road_env.TimeDomainPenalty` (the same samples: the same
    :func:`~road_env.penalties.scored_road_set` and
    :func:`~road_env.penalties.scored_window`), ``hp`` the zero-phase high-pass; the
    penalty is its mean over roads.

    The recovered road is linear in ``a`` and ``b``,
    ``hp(recovered) - hp(true) = a hp(zs'') + b hp(zu'') + (hp(L zu'') - hp(true))``, so
    each road's squared error is a quadratic form in ``[a, b, 1]`` with a 3 x 3 Gram
    matrix of those three signals over the window. The first two are filtered once; the
    third costs one integrator run and one zero-phase high-pass per distinct leak rate
    (the last :data:`_LEAK_CACHE` are kept). A candidate then costs a few multiply-adds
    per road.

    Parameters
    ----------
    road_set : RoadSet
        Roads and their measured accelerations; sensor set ``"both"``.
    car : QuarterCar
        The nominal car: its ratios are :attr:`nominal`.
    highpass : HighPass
        Filter that removes what no accelerometer sees.
    transient_s, tail_s : float
        Seconds skipped at the start and at the end.
    backend : {"auto", "compiled", "numpy"}
        The recursions of each new leak rate: compiled (:mod:`road_env.interleaved`),
        numpy block recursions, or compiled where available (the default).

    Raises
    ------
    ValueError
        If the road set does not hold both accelerometers, the window leaves no samples
        or a road is flat after the high-pass.

    Notes
    -----
    An instance keeps scratch buffers and a cache: use one instance per thread.
    """

    def __init__(self, road_set: RoadSet, car: QuarterCar, *, highpass: HighPass | None = None,
                 transient_s: float = 2.0, tail_s: float = 0.5,
                 backend: Literal["auto", "compiled", "numpy"] = "auto") -> None:
        check_backend(backend)
        if road_set.sensors != "both":
            raise ValueError(f"the tyre-force recovery needs both accelerometers; the road "
                             f"set has sensor set {road_set.sensors!r}")
        road_set = scored_road_set(road_set)
        self.road_set = road_set
        self.car = car
        self.highpass = HighPass() if highpass is None else highpass
        self.window = scored_window(road_set, transient_s, tail_s)
        fs, window = road_set.fs, self.window
        true_hp = self.highpass.zero_phase(road_set.road, fs)[:, window]
        self.true_power = np.einsum("rk,rk->r", true_hp, true_hp)
        if np.any(self.true_power <= 0):
            raise ValueError("a road of the set is flat after the high-pass; it cannot be scored")
        self._true_hp = true_hp
        accel_hp = self.highpass.zero_phase(road_set.measured, fs)[..., window]
        self._accel_hp = accel_hp  # (roads, 2, window)
        self._accel_gram = np.einsum("rik,rjk->rij", accel_hp, accel_hp)
        # The high-pass's forward pass of the true roads, from the steady state of their
        # first sample as in sosfiltfilt; per leak only the integrated road's is run.
        self._filter = DiscreteSystem.from_sos(self.highpass.sos(fs))
        road = road_set.road
        self._true_forward = self._filter.simulate(road, self._filter.steady_state(
            road[:, 0]))[0][:, 0, :]
        self._lanes = None
        self._work = Workspace()
        fits = self._filter.n_states + 2 <= interleaved.MAX_STATES
        if backend != "numpy" and interleaved.AVAILABLE and fits:
            self._lanes = (interleaved.interleave(road_set.measured[:, 1, :]),
                           interleaved.interleave(self._true_forward),
                           interleaved.interleave(accel_hp.transpose(1, 0, 2)))
        self._leak_terms: OrderedDict[float, tuple[np.ndarray, np.ndarray]] = OrderedDict()

    @property
    def nominal(self) -> TyreForceRecovery:
        """The recovery with the nominal car's ratios and the default leak."""
        return TyreForceRecovery.from_car(self.car)

    def recovery(self, parameters: np.ndarray) -> TyreForceRecovery:
        """The recovery these parameters ``[a, b, leak]`` make."""
        return TyreForceRecovery.from_parameters(parameters)

    def recover(self, parameters: np.ndarray) -> np.ndarray:
        """Raw recovered roads ``(n_roads, n_samples)`` (not high-passed)."""
        return self.recovery(parameters).recover(self.road_set.measured, self.road_set.fs)

    def error(self, parameters: np.ndarray) -> np.ndarray:
        """``hp(recovered) - hp(true)`` for every road, ``(n_roads, n_samples)``, directly."""
        fs = self.road_set.fs
        return (self.highpass.zero_phase(self.recover(parameters), fs)
                - self.highpass.zero_phase(self.road_set.road, fs))

    def _terms(self, leak: float) -> tuple[np.ndarray, np.ndarray]:
        """``(cross, power)`` of ``w = hp(L zu'') - hp(true)``: ``<hp(r_i), w>`` per road and
        sensor ``(roads, 2)``, and ``<w, w>`` per road."""
        if leak in self._leak_terms:
            self._leak_terms.move_to_end(leak)
        else:
            self._prepare([leak])
        return self._leak_terms[leak]

    def _prepare(self, leaks: list[float]) -> None:
        """Integrate and filter the leak rates not cached yet.

        Per leak: the integrator and the high-pass's forward pass as one chained system
        run from rest (the integrated road starts at exactly 0, so the forward pass of the
        zero-phase filter starts from the zero state), less the true roads' forward pass,
        then the backward pass from the steady state of the last sample; both by
        :meth:`road_env.lti.DiscreteSystem.simulate` (the compiled recursion where built).
        By linearity this is ``hp(L zu'') - hp(true)`` of :meth:`HighPass.zero_phase`.
        """
        for leak in dict.fromkeys(leaks):  # the ones asked for are the last to go
            if leak in self._leak_terms:
                self._leak_terms.move_to_end(leak)
        missing = [leak for leak in dict.fromkeys(leaks) if leak not in self._leak_terms]
        road_set = self.road_set
        unsprung = road_set.measured[:, 1, :]
        with single_threaded_blas():
            for leak in missing:
                integrator = TyreForceRecovery((1.0, 1.0), leak).integrator(road_set.fs)
                chain = integrator.discrete.then(self._filter)
                start = np.zeros((road_set.n_roads, chain.n_states))
                start[:, :2] = integrator.shifted_state(None, unsprung[:, 0])
                if self._lanes is not None:
                    self._leak_terms[leak] = self._terms_compiled(chain, start)
                    continue
                forward = chain.simulate(unsprung, start)[0][:, 0, :] - self._true_forward
                backward = self._filter.simulate(
                    forward[:, ::-1], self._filter.steady_state(forward[:, -1]))[0][:, 0, ::-1]
                w = backward[:, self.window]
                self._leak_terms[leak] = (np.einsum("rik,rk->ri", self._accel_hp, w),
                                          np.einsum("rk,rk->r", w, w))
        while len(self._leak_terms) > max(_LEAK_CACHE, len(leaks)):
            self._leak_terms.popitem(last=False)

    def _terms_compiled(self, chain: DiscreteSystem, start: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_prepare`'s two passes by the compiled recursion, in the interleaved
        layout kept from call to call (no per-leak re-layout of the roads)."""
        unsprung, true_forward, accel = self._lanes
        n_roads = self.road_set.n_roads
        signal = self._work.get("lanes", true_forward.shape)
        state = interleaved.interleave_states(start)
        interleaved.run(chain, unsprung, state, signal, subtract=true_forward)
        state = np.ascontiguousarray(
            self._filter.steady_state(signal[:, -1, :]).transpose(0, 2, 1))
        squares = np.empty((signal.shape[0], interleaved.LANES))
        window = (self.window.start, self.window.stop)
        interleaved.run(self._filter, signal, state, signal, reverse=True, squares=squares,
                        window=window)
        cross = np.einsum("gksl,gkl->gls", accel, signal[:, window[0]:window[1]])
        return (cross.reshape(-1, 2)[:n_roads].copy(), squares.reshape(-1)[:n_roads].copy())

    def per_road(self, parameters: np.ndarray) -> np.ndarray:
        """Relative squared error of each road, ``(n_roads,)``."""
        p = np.asarray(parameters, dtype=float).reshape(-1)
        TyreForceRecovery.from_parameters(p)  # validates
        cross, power = self._terms(float(p[2]))
        ab = p[:2]
        squared = (np.einsum("i,rij,j->r", ab, self._accel_gram, ab) + 2.0 * cross @ ab
                   + power)
        # Rounding can leave a tiny negative where the error is ~1e-8 of the road.
        return np.fmin(np.maximum(squared, 0.0) / self.true_power, UNSTABLE_PENALTY)

    def evaluate(self, parameters: np.ndarray) -> PenaltyResult:
        """Score one candidate ``[a, b, leak]``."""
        per_road = self.per_road(parameters)
        leak = float(np.asarray(parameters, dtype=float).reshape(-1)[2])
        return PenaltyResult(float(np.mean(per_road)), per_road,
                             float(np.mean(np.sqrt(per_road))), True, leak)

    def __call__(self, parameters: np.ndarray) -> float:
        return self.evaluate(parameters).penalty

    def batch(self, parameters: np.ndarray) -> np.ndarray:
        """Penalties of a population ``(n_candidates, 3)`` of ``[a, b, leak]`` rows.

        Candidates are grouped by leak rate: each distinct one costs one integrator run;
        the ratios of all candidates of a group are scored by one batched quadratic form.
        """
        parameters = np.asarray(parameters, dtype=float)
        if parameters.ndim != 2 or parameters.shape[1] != 3:
            raise ValueError(f"parameters must have shape (n_candidates, 3) (a, b, leak), "
                             f"got {parameters.shape}")
        out = np.empty(parameters.shape[0])
        leaks = np.unique(parameters[:, 2])
        self._prepare([float(leak) for leak in leaks])
        for leak in leaks:
            rows = np.flatnonzero(parameters[:, 2] == leak)
            for row in rows:  # validate every candidate
                TyreForceRecovery.from_parameters(parameters[row])
            cross, power = self._leak_terms[float(leak)]
            ab = parameters[rows, :2]  # (c, 2)
            squared = (np.einsum("ci,rij,cj->cr", ab, self._accel_gram, ab)
                       + 2.0 * ab @ cross.T + power)
            per_road = np.fmin(np.maximum(squared, 0.0) / self.true_power, UNSTABLE_PENALTY)
            out[rows] = per_road.mean(axis=1)
        return out


class TyreForceFrequencyPenalty:
    """``sum_f |1 - T(j 2 pi f)|^2`` of the tyre-force recovery on a linear car.

    With ``use_phase=False`` only the magnitude counts: ``sum_f (1 - |T|)^2``. On the car
    whose ratios are used, with no leak, ``T = 1`` exactly (the penalty is degenerate
    without mismatch, as the observer's is).

    Parameters
    ----------
    car : QuarterCar
        The car that makes the measurements unless ``plant_car`` is given.
    frequencies_hz : sequence of float
        Where to compare, Hz.
    use_phase : bool
        Whether the phase counts.
    plant_car : QuarterCar, optional
        Another car that makes the measurements.
    """

    def __init__(self, car: QuarterCar,
                 frequencies_hz: tuple[float, ...] = DEFAULT_FREQUENCIES_HZ,
                 use_phase: bool = True, plant_car: QuarterCar | None = None) -> None:
        freqs = checked_frequencies(frequencies_hz)
        self.frequencies_hz = freqs
        self.use_phase = bool(use_phase)
        self.plant = quarter_car_model(car if plant_car is None else plant_car, "both")

    def response(self, parameters: np.ndarray) -> np.ndarray:
        """``T(j 2 pi f)`` at the penalty's frequencies."""
        return TyreForceRecovery.from_parameters(parameters).frequency_response(
            self.frequencies_hz, self.plant)

    def __call__(self, parameters: np.ndarray) -> float:
        t = self.response(parameters)
        if self.use_phase:
            return float(np.sum(np.abs(1.0 - t) ** 2))
        return float(np.sum((1.0 - np.abs(t)) ** 2))
