"""The streaming stage of the fixed-lag Kalman smoother (:mod:`road_env.fixed_lag`).

The smoother is an LTI filter from the accelerations to the road delayed by the lag ``L``:

* the steady-state predictor ``x_{k+1|k} = A_p x_{k|k-1} + B_p y_k``, giving the innovation
  ``e_k = y_k - H x_{k|k-1}`` and the predicted road ``zr_{k|k-1}``;
* at sample ``k`` the output is the estimate of road sample ``k - L``:
  ``zr_{k-L|k-L-1} + sum_{m=0..L} c_m . e_{k-L+m}``, an FIR of ``L + 1`` taps on each
  innovation (:class:`road_env.runtime.stream_filters.StreamingFIR`: overlap-save FFT for
  blocks, a ring buffer for single samples) plus the predicted road delayed by ``L``.

The first ``L`` outputs describe samples before the stream's start and are 0 (the stream
starts from rest, as the high-pass's history does). At the end (:meth:`KalmanStage.flush`)
the last ``L`` estimates are completed with zero innovations: the smoother of all the data
there, exactly :meth:`road_env.FixedLagSmoother.smooth`.

With a damper asymmetry (``FixedLagSmoother.rebound_compression`` other than 1) the
predictor is the switched one (:func:`road_env.switched.run_switched`, a per-sample loop,
compiled where built) and the FIR the linear-equivalent car's, as
:meth:`road_env.FixedLagSmoother.smooth` runs them; the state is the same vector.

The state is one vector: the outputs still to mask (``min(count, L)`` of the samples
seen), the predictor's state, each innovation's last ``L`` values and the last ``L``
predicted roads.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from road_env.fixed_lag import FixedLagSmoother
from road_env.lti import DiscreteSystem, single_threaded_blas
from road_env.runtime.stream_filters import StreamingFIR
from road_env.switched import run_switched

__all__ = ["KalmanStage"]


class _Delay:
    """``y[k] = x[k - L]`` from rest, in blocks or one sample at a time."""

    def __init__(self, lag: int) -> None:
        self.lag = lag
        self.buffer = np.zeros(lag)
        self._pos = 0  # the oldest sample, in the ring of the per-sample path

    def history(self) -> np.ndarray:
        """The last ``L`` inputs, oldest first."""
        return np.roll(self.buffer, -self._pos)

    def set_history(self, history: np.ndarray) -> None:
        self.buffer = np.array(history, dtype=float)
        self._pos = 0

    def block(self, x: np.ndarray) -> np.ndarray:
        if self.lag == 0:
            return x
        full = np.concatenate([self.history(), x])
        self.buffer = full[-self.lag:].copy()
        self._pos = 0
        return full[:x.size]

    def step(self, x: float) -> float:
        if self.lag == 0:
            return x
        out = float(self.buffer[self._pos])
        self.buffer[self._pos] = x
        self._pos = (self._pos + 1) % self.lag
        return out


class KalmanStage:
    """The fixed-lag smoother of one parameter vector ``[corner_hz, level, noise_std, lag_s]``.

    Parameters
    ----------
    smoother : FixedLagSmoother
        The design (car, sensors, sample rate, parameters).
    """

    def __init__(self, smoother: FixedLagSmoother) -> None:
        self.smoother = smoother
        self.gains = smoother.parameters
        self.latency_samples = smoother.lag_samples
        a_p, b_p, h = smoother.predictor
        self._a, self._b, self._h = a_p, b_p, h
        self._m = h.shape[0]
        n = a_p.shape[0]
        # The predictor in blocks: one single-input system per accelerometer; outputs the
        # predicted accelerations H x and the road state (superposition of the inputs).
        c = np.vstack([h, np.eye(n)[-1:]])
        self._systems = [DiscreteSystem(a_p, b_p[:, ch], c, np.zeros(self._m + 1))
                         for ch in range(self._m)]
        # FIR taps w_i = c_{L-i}: output k sums c_m e_{k-L+m}.
        self._firs = [StreamingFIR(smoother.taps[ch, ::-1]) for ch in range(self._m)]
        self._delay = _Delay(self.latency_samples)
        self._switched = smoother.switched_predictor if smoother.is_switched else None
        self.x = np.zeros(n)
        self.count = 0  # samples seen, up to L (the outputs before it are masked)
        self.started = False

    @classmethod
    def build(cls, gain_file: Any, gains: Any) -> KalmanStage:
        """The stage of ``gains`` on the gain file's car, sensors and sample rate.

        Raises
        ------
        ValueError
            If the parameters are out of range or the model has no steady-state gains.
        """
        ratio = gain_file.kalman.rebound_compression if gain_file.kalman is not None else 1.0
        return cls(FixedLagSmoother.from_parameters(gain_file.car, gain_file.sensors,
                                                    gain_file.sample_rate_hz, gains, ratio))

    # -- samples ---------------------------------------------------------------------------
    def process(self, block: np.ndarray) -> np.ndarray:
        """Accelerations ``(n, n_sensors)`` in, the road ``L`` samples back ``(n,)`` out."""
        n = block.shape[0]
        if n == 0:
            return np.empty(0)
        self.started = True
        if self._switched is not None:
            e, predicted, self.x = run_switched(*self._switched, block, self.x)
            road = self._delay.block(predicted)
            for ch, fir in enumerate(self._firs):
                road = road + fir.block(e[:, ch])
            return self._mask(road)
        y = np.ascontiguousarray(block.T)  # (m, n)
        states = np.zeros((self._m, self.x.size))
        states[0] = self.x  # the carried state enters once; the rest is superposition
        outputs = np.zeros((self._m + 1, n))
        with single_threaded_blas():
            for ch, system in enumerate(self._systems):
                out, states[ch] = system.simulate(y[ch], states[ch], method="blocks")
                outputs += out
        self.x = states.sum(axis=0)
        innovations = y - outputs[:self._m]
        road = self._delay.block(outputs[self._m])
        for ch, fir in enumerate(self._firs):
            road = road + fir.block(innovations[ch])
        return self._mask(road)

    def _mask(self, road: np.ndarray) -> np.ndarray:
        """Zero the outputs that describe samples before the stream's start."""
        lag, seen = self.latency_samples, self.count
        if seen < lag:
            road[:lag - seen] = 0.0
        self.count = min(lag, seen + road.size)
        return road

    def step(self, values: list[float]) -> float:
        """One sample (plain floats) in, the road ``L`` samples back out."""
        self.started = True
        x = self.x
        a, b, h = self._a, self._b, self._h
        if self._switched is not None:  # the damper regime of the predicted state
            regime = 0 if x[3] - x[2] > 0 else 1
            a, b, h = (matrices[regime] for matrices in self._switched)
        predicted = h @ x
        road = self._delay.step(float(x[-1]))
        for ch, fir in enumerate(self._firs):
            road += fir.step(values[ch] - float(predicted[ch]))
        self.x = a @ x + b @ np.asarray(values, dtype=float)
        if self.count < self.latency_samples:
            self.count += 1
            return 0.0
        return road

    def flush(self, values: list[float]) -> np.ndarray:
        """End of stream: the last ``L`` estimates, completed with zero innovations (the
        smoother of all the data there)."""
        lag = self.latency_samples
        if lag == 0:
            return np.empty(0)
        road = self._delay.block(np.zeros(lag))
        for fir in self._firs:
            road = road + fir.block(np.zeros(lag))
        return self._mask(road)

    # -- state -----------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """``[count, x (n), innovation histories (m x L), predicted-road history (L)]``."""
        return np.concatenate([[float(self.count)], self.x,
                               *(fir.history() for fir in self._firs), self._delay.history()])

    @classmethod
    def from_state(cls, gain_file: Any, gains: Any, state: np.ndarray,
                   started: bool) -> KalmanStage:
        """The stage of ``gains`` continuing from :meth:`state` (ValueError for a state of
        another shape or a count that is not a whole number in ``0..L``)."""
        stage = cls.build(gain_file, gains)
        state = np.asarray(state, dtype=float).reshape(-1)
        lag, n = stage.latency_samples, stage.x.size
        expected = 1 + n + (stage._m + 1) * lag
        if state.size != expected:
            raise ValueError(f"kalman stage state must have {expected} entries, got {state.size}")
        count = state[0]
        if not (count == round(count) and 0 <= count <= lag):
            raise ValueError(f"kalman stage state: count must be a whole number in 0..{lag}, "
                             f"got {count!r}")
        stage.count = int(count)
        stage.x = state[1:1 + n].copy()
        start = 1 + n
        for fir in stage._firs:
            fir.set_history(state[start:start + lag])
            start += lag
        stage._delay.set_history(state[start:start + lag])
        stage.started = started
        return stage

    def hand_over(self, new: KalmanStage, values: np.ndarray) -> None:
        """Kalman files hold no adaptive policy: a switch never happens."""
        raise NotImplementedError("a kalman stage does not switch parameters in a stream")
