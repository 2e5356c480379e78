"""The compiled recursion of a single-output system, eight signals at a time.

:mod:`road_env.lti`'s block recursion turns the state update into matrix products, which
numpy runs at BLAS speed but with many passes over memory. This module runs the plain
recursion (the one ``control.forced_response`` steps in Python)

    q[k] = sum_j w_j u_j[k],   y[k] = C x[k] + D q[k],   x[k+1] = A x[k] + B q[k]

in C (``road_env/_recursion.c``), over signals laid out in groups of :data:`LANES`
interleaved sample by sample, ``(n_groups, n_samples, n_inputs, LANES)``: each step is then
a few vector operations on eight signals at once, with the state in registers. A penalty
evaluation keeps its signals in this layout from one candidate to the next.

The extension is built at install (it needs a C compiler); :data:`AVAILABLE` says whether
it was, and callers fall back to the numpy block recursion when it was not.
"""

from __future__ import annotations

import math

import numpy as np

from road_env.lti import DiscreteSystem, initial_states

try:
    from road_env import _recursion
except ImportError:  # built without a C compiler: callers use the numpy block recursion
    _recursion = None

__all__ = [
    "AVAILABLE",
    "LANES",
    "MAX_STATES",
    "deinterleave",
    "deinterleave_states",
    "interleave",
    "interleave_states",
    "n_groups",
    "run",
    "simulate",
]

#: Signals per group: one 512-bit vector of float64 (two 256-bit ones).
LANES = 8
#: Largest state dimension compiled.
MAX_STATES = 12
#: Whether the compiled module was built and imports.
AVAILABLE = _recursion is not None


def n_groups(n_rows: int) -> int:
    """Groups of :data:`LANES` that hold ``n_rows`` signals (the last one padded)."""
    return -(-n_rows // LANES)


def interleave(signals: np.ndarray) -> np.ndarray:
    """Lay signals out for :func:`run`.

    Parameters
    ----------
    signals : numpy.ndarray
        ``(n_rows, n_samples)``, or ``(n_inputs, n_rows, n_samples)`` for several inputs.

    Returns
    -------
    numpy.ndarray
        ``(n_groups, n_samples, LANES)``, or ``(n_groups, n_samples, n_inputs, LANES)``,
        C-contiguous; the rows that pad the last group are zero.
    """
    signals = np.asarray(signals, dtype=float)
    single = signals.ndim == 2
    if single:
        signals = signals[None]
    if signals.ndim != 3:
        raise ValueError(f"signals must be (n_rows, n_samples) or (n_inputs, n_rows, "
                         f"n_samples), got shape {signals.shape}")
    n_inputs, n_rows, n_samples = signals.shape
    out = np.zeros((n_groups(n_rows), n_samples, n_inputs, LANES))
    for row in range(n_rows):  # one strided copy a signal: no pass over the padding
        group, lane = divmod(row, LANES)
        out[group, :, :, lane] = signals[:, row, :].T
    return out[:, :, 0] if single else out


def interleave_states(states: np.ndarray) -> np.ndarray:
    """States ``(n_rows, n_states)`` as :func:`run` takes them, ``(n_groups, n_states, LANES)``.

    The rows that pad the last group get the zero state.
    """
    states = np.asarray(states, dtype=float)
    n_rows, n_states = states.shape
    padded = np.zeros((n_groups(n_rows) * LANES, n_states))
    padded[:n_rows] = states
    return np.ascontiguousarray(padded.reshape(-1, LANES, n_states).transpose(0, 2, 1))


def deinterleave_states(states: np.ndarray, n_rows: int) -> np.ndarray:
    """``(n_groups, n_states, LANES)`` back to ``(n_rows, n_states)`` (a new array)."""
    groups, n_states, width = states.shape
    if width != LANES or n_rows > groups * LANES:
        raise ValueError(f"states of shape {states.shape} do not hold {n_rows} signals")
    return np.ascontiguousarray(states.transpose(0, 2, 1).reshape(-1, n_states)[:n_rows])


def deinterleave(lanes: np.ndarray, n_rows: int) -> np.ndarray:
    """``(n_groups, n_samples, LANES)`` back to ``(n_rows, n_samples)`` (a new array)."""
    groups, n_samples, width = lanes.shape
    if width != LANES or n_rows > groups * LANES:
        raise ValueError(f"lanes of shape {lanes.shape} do not hold {n_rows} signals")
    return np.ascontiguousarray(lanes.transpose(0, 2, 1).reshape(groups * LANES, n_samples)
                                [:n_rows])


def run(system: DiscreteSystem, u: np.ndarray, state: np.ndarray, y: np.ndarray,
        weights: np.ndarray | None = None, reverse: bool = False, *,
        subtract: np.ndarray | None = None, profile: np.ndarray | None = None,
        scale: np.ndarray | None = None, squares: np.ndarray | None = None,
        window: tuple[int, int] | None = None) -> None:
    """Run ``system`` over interleaved signals, writing ``y`` and updating ``state``.

    ``y[k] = C x[k] + D q[k] - subtract[k] - profile[k] * scale``, the last two terms
    only where given: corrections that would otherwise cost a pass over memory each.

    Parameters
    ----------
    system : DiscreteSystem
        Single output, at most :data:`MAX_STATES` states.
    u : numpy.ndarray
        ``(n_groups, n_samples, n_inputs, LANES)`` (or ``(n_groups, n_samples, LANES)``
        for one input), C-contiguous float64.
    state : numpy.ndarray
        ``(n_groups, n_states, LANES)``: the state before the first sample processed; on
        return, the state after the last one.
    y : numpy.ndarray
        ``(n_groups, n_samples, LANES)`` outputs. With one input it may be ``u`` itself
        (the recursion reads each sample before it writes it).
    weights : numpy.ndarray, optional
        ``(n_inputs,)``: the system's input is ``sum_j weights[j] u_j``; ones by default.
    reverse : bool
        Run from the last sample to the first (the recursion on the time-reversed
        signals, outputs in their original places).
    subtract : numpy.ndarray, optional
        ``(n_groups, n_samples, LANES)`` taken from the outputs.
    profile, scale : numpy.ndarray, optional
        ``(n_samples,)`` and ``(n_groups, LANES)``: ``profile[k] * scale`` taken from the
        outputs (one sequence, a multiple of it per signal). Both or neither.
    squares : numpy.ndarray, optional
        ``(n_groups, LANES)``, receives the sum of the squared outputs over ``window``.
    window : (int, int), optional
        ``start, stop`` sample indices of that sum; all samples by default.

    Raises
    ------
    RuntimeError
        If the compiled module is not available (:data:`AVAILABLE`).
    ValueError
        If the system or the arrays do not fit.
    """
    if _recursion is None:
        raise RuntimeError("road_env._recursion was not built (no C compiler at install); "
                           "use road_env.lti's block recursion")
    if system.n_outputs != 1:
        raise ValueError(f"the compiled recursion has one output, the system {system.n_outputs}")
    n_samples = u.shape[1]
    n_inputs = 1 if u.ndim == 3 else u.shape[2]
    w = np.ones(n_inputs) if weights is None else np.ascontiguousarray(weights, dtype=float)
    start, stop = (0, n_samples) if window is None else window
    _recursion.run(np.ascontiguousarray(system.A), np.ascontiguousarray(system.B),
                   np.ascontiguousarray(system.C[0]), float(system.D[0]), w, state, u, y,
                   n_samples, bool(reverse), subtract=subtract, profile=profile, scale=scale,
                   squares=squares, start=start, stop=stop)


def simulate(system: DiscreteSystem, u: np.ndarray, x0: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`DiscreteSystem.simulate` by the compiled recursion: any layout in and out.

    Parameters
    ----------
    system : DiscreteSystem
        Single output, at most :data:`MAX_STATES` states.
    u : numpy.ndarray
        Input samples ``(..., n_samples)``.
    x0 : numpy.ndarray, optional
        Initial state ``(..., n_states)``, broadcast against the leading axes of ``u``;
        zero by default.

    Returns
    -------
    y : numpy.ndarray
        ``(..., 1, n_samples)``.
    x_next : numpy.ndarray
        ``(..., n_states)``, the state after the last sample.
    """
    u = np.asarray(u, dtype=float)
    lead, n_samples = u.shape[:-1], u.shape[-1]
    n = system.n_states
    rows = u.reshape(math.prod(lead), n_samples)
    lanes = interleave(rows)
    state = interleave_states(initial_states(x0, lead, n))
    run(system, lanes, state, lanes)
    y = deinterleave(lanes, rows.shape[0]).reshape(*lead, 1, n_samples)
    return y, deinterleave_states(state, rows.shape[0]).reshape(*lead, n)
