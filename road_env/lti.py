"""Exact simulation of linear systems, fast: block recursions on matrix products.

``control.forced_response`` and ``scipy.signal.lsim`` hold the input linear between samples
(first-order hold) and step the exact recursion

    x[k+1] = Ad x[k] + Bd0 u[k] + Bd1 u[k+1]

one sample at a time in Python. :func:`foh_discretise` computes the same ``Ad``, ``Bd0``,
``Bd1`` (the same block matrix exponential); :class:`FOHSystem` then evaluates the same
recursion in blocks of :data:`BLOCK` samples:

* the change of state ``xi[k] = x[k] - Bd1 u[k]`` makes it a standard discrete system
  ``xi[k+1] = Ad xi[k] + (Ad Bd1 + Bd0) u[k]``, ``y = C xi + (C Bd1 + D) u``;
* inside a block the output is a convolution with the first ``BLOCK`` Markov parameters
  plus the free response of the state at the block's start: one matrix product (BLAS)
  for every block of every signal at once;
* the states at the block starts follow ``s[b+1] = A^BLOCK s[b] + z[b]``, solved for all
  blocks by a prefix scan in ``log2(number of blocks)`` matrix products.

No step is a Python loop over samples, and nothing depends on how the poles cluster (a
cascade of second-order sections loses digits for poles near ``z = 1``, which fast
sampling of slow modes makes). Agreement with ``control.forced_response`` is about 1e-13
of the peak (``tests/test_lti.py`` checks 1e-9). Any initial state can be given and the
final state is returned, so a long signal can be processed in chunks with the same result.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Literal

import numpy as np
import scipy.linalg
import scipy.linalg.blas
import scipy.signal
from threadpoolctl import ThreadpoolController

__all__ = [
    "BLOCK",
    "GRANULE",
    "GROUP",
    "DiscreteSystem",
    "FOHDiscretisation",
    "FOHSystem",
    "Workspace",
    "foh_discretise",
    "free_response",
    "initial_states",
    "single_threaded_blas",
]

#: Samples per block of the block recursion: large enough for BLAS to be efficient,
#: small enough that the wasted upper half of the block Toeplitz matrix stays cheap.
BLOCK = 32
#: Blocks per super-block of the two-level recursion.
GROUP = 8
#: Samples per super-block: fast paths want signals a whole number of these long.
GRANULE = BLOCK * GROUP


@dataclass(frozen=True)
class FOHDiscretisation:
    """Matrices of the exact first-order-hold recursion at sample interval ``dt``."""

    Ad: np.ndarray
    Bd0: np.ndarray
    Bd1: np.ndarray
    dt: float


def foh_discretise(a: np.ndarray, b: np.ndarray, dt: float) -> FOHDiscretisation:
    """Discretise ``x' = A x + B u`` for an input held linear between samples.

    Uses the same block matrix exponential as ``control.forced_response``, so both
    produce the same ``Ad``, ``Bd0`` and ``Bd1`` to the last bit.

    Parameters
    ----------
    a : numpy.ndarray
        State matrix, ``(n, n)``.
    b : numpy.ndarray
        Input matrix, ``(n, m)``.
    dt : float
        Sample interval in seconds, positive.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    n, m = b.shape
    block = np.zeros((n + 2 * m, n + 2 * m))  # [[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]
    block[:n, :n] = a * dt
    block[:n, n:n + m] = b * dt
    block[n:n + m, n + m:] = np.identity(m)
    expm = scipy.linalg.expm(block)
    bd1 = expm[:n, n + m:]
    bd0 = expm[:n, n:n + m] - bd1
    return FOHDiscretisation(Ad=expm[:n, :n], Bd0=bd0, Bd1=bd1, dt=float(dt))


_BLAS_LIBRARIES: list | None = None


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run BLAS on one thread inside the block.

    The block recursions make many medium-sized products; on a few shared cores, BLAS
    threads cost more in start-up and spinning than they gain (twice the wall time, measured
    on 2 cores). Parallelise across candidates or drives (processes) instead.

    The BLAS libraries are found once (threadpoolctl); entering and leaving then costs two
    calls into each library, a few microseconds, where a fresh ``threadpool_limits`` costs
    tens (it runs once per penalty evaluation).
    """
    global _BLAS_LIBRARIES
    if _BLAS_LIBRARIES is None:
        _BLAS_LIBRARIES = [lib for lib in ThreadpoolController().lib_controllers
                           if lib.user_api == "blas"]
    previous = [lib.get_num_threads() for lib in _BLAS_LIBRARIES]
    changed = [(lib, n) for lib, n in zip(_BLAS_LIBRARIES, previous, strict=True) if n != 1]
    for lib, _ in changed:
        lib.set_num_threads(1)
    try:
        yield
    finally:
        for lib, n in changed:
            lib.set_num_threads(n)


class Workspace:
    """Named scratch arrays reused across calls.

    Fresh multi-megabyte arrays cost page faults on every call, often more than the
    arithmetic; a hot loop (one penalty evaluation after another) keeps one workspace.
    Not thread-safe: one workspace per thread.
    """

    def __init__(self) -> None:
        self._arrays: dict[str, np.ndarray] = {}

    def __getstate__(self) -> dict:
        # Scratch only: a pickled copy (a worker process, a saved env) starts empty.
        return {"_arrays": {}}

    def get(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        """An uninitialised array of ``shape``, the same memory as last time if it fits."""
        size = math.prod(shape)
        array = self._arrays.get(name)
        if array is None or array.size < size:
            array = np.empty(size)
            self._arrays[name] = array
        return array[:size].reshape(shape)


class DiscreteSystem:
    """Single-input discrete system ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``.

    Parameters
    ----------
    A : array_like
        ``(n, n)``.
    B : array_like
        ``(n,)``: one input.
    C : array_like
        ``(p, n)``: ``p`` outputs.
    D : array_like
        ``(p,)``.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> None:
        self.A = np.asarray(A, dtype=float)
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise ValueError(f"A must be square, got shape {self.A.shape}")
        self.B = np.asarray(B, dtype=float).reshape(n)
        self.C = np.asarray(C, dtype=float).reshape(-1, n)
        self.D = np.asarray(D, dtype=float).reshape(self.C.shape[0])

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    @classmethod
    def from_sos(cls, sos: np.ndarray) -> DiscreteSystem:
        """State-space form of a cascade of second-order sections (two states a section).

        Section by section, so it is as well conditioned as the sections themselves, not
        like the companion form of the whole polynomial.
        """
        system = None
        for section in np.atleast_2d(sos):
            a, b, c, d = scipy.signal.tf2ss(section[:3], section[3:])
            # The transposed (observable) form, as in sosfilt's direct form II transposed:
            # its states are partial sums of the output and stay of the signal's size,
            # where the controllable form's grow as 1 / (1 + a1 + a2) for poles near 1.
            part = cls(a.T, c[0], b.T, d[:, 0])
            system = part if system is None else system.then(part)
        if system is None:
            raise ValueError("sos must hold at least one section")
        return system

    def then(self, other: DiscreteSystem) -> DiscreteSystem:
        """This single-output system followed by ``other`` (series connection)."""
        if self.n_outputs != 1:
            raise ValueError("only a single-output system can feed another")
        n1, n2 = self.n_states, other.n_states
        a = np.zeros((n1 + n2, n1 + n2))
        a[:n1, :n1] = self.A
        a[n1:, :n1] = np.outer(other.B, self.C[0])
        a[n1:, n1:] = other.A
        b = np.concatenate([self.B, other.B * self.D[0]])
        c = np.hstack([np.outer(other.D, self.C[0]), other.C])
        d = other.D * self.D[0]
        return DiscreteSystem(a, b, c, d)

    def steady_state(self, u: np.ndarray) -> np.ndarray:
        """State that a constant input ``u`` holds at rest, ``(I - A)^-1 B u``.

        ``u`` may be an array; the result has a trailing axis of states.
        """
        return np.asarray(u, dtype=float)[..., None] * self._rest

    @cached_property
    def _rest(self) -> np.ndarray:
        return np.linalg.solve(np.identity(self.n_states) - self.A, self.B)

    @cached_property
    def kernel(self) -> BlockKernel:
        """The precomputed matrices of the block recursion (built on first use)."""
        return BlockKernel(self, BLOCK)

    def simulate(self, u: np.ndarray, x0: np.ndarray | None = None,
                 method: Literal["auto", "compiled", "blocks"] = "auto"
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Response to ``u`` along its last axis.

        Parameters
        ----------
        u : numpy.ndarray
            Input samples ``(..., n_samples)``.
        x0 : numpy.ndarray, optional
            Initial state ``(..., n_states)`` (broadcast against the leading axes of
            ``u``); zero by default.
        method : {"auto", "compiled", "blocks"}
            ``"compiled"``: the sample-by-sample recursion in C (:mod:`road_env.interleaved`;
            one output, at most 12 states), more accurate for poles near z = 1 and
            faster on several signals at once or short ones; ``"blocks"``: the block
            recursion of this module (any system, numpy only; the faster on one long
            signal, whose steps the compiled recursion cannot spread over its eight
            lanes); ``"auto"``: compiled where it applies, was built and is the faster.

        Returns
        -------
        y : numpy.ndarray
            Outputs ``(..., n_outputs, n_samples)``.
        x_next : numpy.ndarray
            State after the last sample, ``(..., n_states)``: pass it as ``x0`` of the next
            chunk to continue.
        """
        from road_env import interleaved  # it imports this module

        if method not in ("auto", "compiled", "blocks"):
            raise ValueError(f"method must be 'auto', 'compiled' or 'blocks', got {method!r}")
        fits = self.n_outputs == 1 and self.n_states <= interleaved.MAX_STATES
        if method == "compiled" and not (fits and interleaved.AVAILABLE):
            raise ValueError("method='compiled' needs one output, at most "
                             f"{interleaved.MAX_STATES} states and the built extension "
                             f"(outputs {self.n_outputs}, states {self.n_states}, built "
                             f"{interleaved.AVAILABLE})")
        u = np.asarray(u, dtype=float)
        # Measured: compiled 9 ns a step for up to 8 signals, blocks 6 ns a sample and
        # signal plus a set-up that the compiled path saves on short signals.
        several_or_short = math.prod(u.shape[:-1]) > 1 or u.shape[-1] <= 4096
        if method == "compiled" or (method == "auto" and fits and interleaved.AVAILABLE
                                    and several_or_short):
            return interleaved.simulate(self, u, x0)
        with single_threaded_blas():
            return self.kernel.run(u, x0)


class BlockKernel:
    """Precomputed matrices of the two-level block recursion of one system.

    Signals are laid out as they come, one row per signal, ``(n_rows, n_samples)``; a
    row is cut into blocks of ``L`` samples and the blocks into super-blocks of ``K``:

    1. ``z[b] = gather @ u[b]``: what each block's input adds to the state after it;
    2. within each super-block, the block-start states from the ``z`` by one product
       with a ``(K n, (K + 1) n)`` matrix, and the state the super-block hands on;
    3. the states at the super-block starts by a short prefix scan along each row;
    4. outputs: the block's input through the Toeplitz matrix of the Markov parameters,
       plus the free response of the block-start state.

    Every step is a matrix product over all blocks of all rows at once.
    """

    def __init__(self, system: DiscreteSystem, block: int = BLOCK, group: int = GROUP) -> None:
        a, b, c, d = system.A, system.B, system.C, system.D
        n, p = system.n_states, system.n_outputs
        self.n, self.p, self.L, self.K = n, p, block, group
        powers = _powers(a, block)  # A^0 .. A^L
        self.powers = powers
        markov = np.empty((block, p))  # h[0] = D, h[j] = C A^(j-1) B
        markov[0] = d
        markov[1:] = (powers[:block - 1] @ b) @ c.T
        # toeplitz[i, o, j] = h_o[j - i] for j >= i: input sample i to output o at sample j.
        lag, causal = _lags(block)
        toeplitz = markov[lag].transpose(0, 2, 1) * causal[:, None, :]
        # observe[m, o, j] = (C A^j)[o, m]: block-start state to output o at sample j.
        observe = (c @ powers[:block]).transpose(2, 1, 0)
        # gather[i] = A^(L-1-i) B: input sample i to the state after the block.
        gather = powers[block - 1::-1] @ b
        step = powers[block]  # A^L: one block
        steps = _powers(step, group)  # (A^L)^0 .. (A^L)^K
        self.step, self.group_step = step, steps[group]
        self._parts = (toeplitz, observe, gather, steps)
        self._matrices: dict[bool, dict[str, np.ndarray]] = {}

    def matrices(self, reverse: bool) -> dict[str, np.ndarray]:
        """The matrices for one direction of time (built on first use)."""
        if reverse not in self._matrices:
            self._matrices[reverse] = self._direction(*self._parts, reverse)
        return self._matrices[reverse]

    def _direction(self, toeplitz: np.ndarray, observe: np.ndarray, gather: np.ndarray,
                   steps: np.ndarray, reverse: bool) -> dict[str, np.ndarray]:
        """The matrices for one direction of time; backward is forward with indices flipped."""
        n, p, block, group = self.n, self.p, self.L, self.K
        if reverse:
            toeplitz, observe, gather = toeplitz[::-1, :, ::-1], observe[:, :, ::-1], gather[::-1]
        # local[(i, a), (j, c)] = (A^L)^(j-1-i)[c, a] for j > i: the z of block i to the
        # start state of block j of the same super-block; column block K: to its end.
        gap, later = _gaps(group)  # j - 1 - i, and whether j > i
        local = (steps.transpose(0, 2, 1)[gap].transpose(0, 2, 1, 3)
                 * later[:, None, :, None])
        # carry[a, (j, c)] = (A^L)^j[c, a]: the super-block's start state to block j's start.
        carry = steps[:group].transpose(2, 0, 1).copy()
        if reverse:
            local = np.concatenate([local[::-1, :, group - 1::-1], local[::-1, :, group:]],
                                   axis=2)
        return {
            "local": np.ascontiguousarray(local.reshape(group * n, (group + 1) * n)),
            "toeplitz": np.ascontiguousarray(toeplitz.reshape(block, p * block)),
            "toeplitz_f": np.asfortranarray(toeplitz.reshape(block, p * block)),
            "observe": np.ascontiguousarray(observe.reshape(n, p * block)),
            "gather": np.ascontiguousarray(gather),
            "carry": np.ascontiguousarray(carry[:, ::-1] if reverse else carry).reshape(
                n, group * n),
        }

    @property
    def granule(self) -> int:
        """Samples per super-block: :meth:`run_rows` wants rows a whole number of them."""
        return self.L * self.K

    def run_rows(self, rows: np.ndarray, state: np.ndarray, workspace: Workspace,
                 reverse: bool = False, destroy_input: bool = False
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The recursion along the rows of ``rows``.

        Parameters
        ----------
        rows : numpy.ndarray
            ``(n_rows, n_samples)`` C-contiguous input, ``n_samples`` a multiple of
            :attr:`granule`.
        state : numpy.ndarray
            ``(n_rows, n)``: state before the first sample processed.
        workspace : Workspace
            Buffers reused from call to call; the output may live in it.
        reverse : bool
            Run backward in time, from the last sample of each row to the first, exactly
            as the forward recursion on the reversed rows, outputs in the original places.
        destroy_input : bool
            With one output, let the output overwrite ``rows`` (saves a buffer and a pass).

        Returns
        -------
        out : numpy.ndarray
            ``(n_rows, n_blocks, p, L)`` outputs.
        end : numpy.ndarray
            ``(n_rows, n)``: state after the last sample processed.
        starts : numpy.ndarray
            ``(n_rows, n_blocks, n)``: state at the start of each block (before its first
            processed sample).
        """
        n, p, block, group = self.n, self.p, self.L, self.K
        n_rows, n_samples = rows.shape
        if n_samples % self.granule:
            raise ValueError(f"rows of {n_samples} samples are not a whole number of "
                             f"{self.granule}-sample super-blocks")
        m = self.matrices(reverse)
        n_blocks = n_samples // block
        n_groups = n_blocks // group
        flat = rows.reshape(n_rows * n_blocks, block)
        # 1. What each block's input adds to the state after it.
        z = workspace.get("z", (n_rows * n_blocks, n))
        np.matmul(flat, m["gather"], out=z)
        # 2. Per super-block: the start states of its blocks and the state it hands on.
        local = workspace.get("local", (n_rows * n_groups, (group + 1) * n))
        np.matmul(z.reshape(n_rows * n_groups, group * n), m["local"], out=local)
        local = local.reshape(n_rows, n_groups, group + 1, n)
        # 3. States at the super-block starts: a prefix scan, groups-major so that every
        # slice is contiguous and each product one BLAS call.
        handed = np.ascontiguousarray(local[:, :, group, :].transpose(1, 0, 2))
        first, edge = (n_groups - 1, 0) if reverse else (0, -1)
        handed[first] += state @ self.group_step.T
        flat_handed = handed.reshape(n_groups * n_rows, n)  # one product per scan step
        shift, step = 1, self.group_step
        while shift < n_groups:
            cut = shift * n_rows
            if reverse:
                flat_handed[:-cut] += flat_handed[cut:] @ step.T
            else:
                flat_handed[cut:] += flat_handed[:-cut] @ step.T
            step = step @ step
            shift *= 2
        group_starts = np.empty((n_rows, n_groups, n))
        if reverse:
            group_starts[:, -1] = state
            group_starts[:, :-1] = handed[1:].transpose(1, 0, 2)
        else:
            group_starts[:, 0] = state
            group_starts[:, 1:] = handed[:-1].transpose(1, 0, 2)
        end = handed[edge].copy()
        # 4. Block starts = local part + free evolution of the super-block's start.
        starts = local[:, :, :group, :].reshape(n_rows * n_groups, group * n)
        starts += group_starts.reshape(-1, n) @ m["carry"]
        starts = starts.reshape(n_rows * n_blocks, n)
        # 5. Outputs: the Toeplitz part, then the free response added in place.
        if p == 1 and destroy_input:
            # B := T^T B on the Fortran view of the rows: flat @ T, in place, half the flops
            # of a full product since T is triangular.
            out = scipy.linalg.blas.dtrmm(1.0, m["toeplitz_f"], flat.T, side=0,
                                          lower=int(reverse), trans_a=1, overwrite_b=1).T
            if not np.shares_memory(out, flat):  # BLAS worked on a copy
                flat[...] = out
                out = flat
        else:
            out = workspace.get("out", (n_rows * n_blocks, p * block))
            np.matmul(flat, m["toeplitz"], out=out)
        _accumulate(out, m["observe"], starts.T)
        return (out.reshape(n_rows, n_blocks, p, block), end,
                starts.reshape(n_rows, n_blocks, n))

    def run(self, u: np.ndarray, x0: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Forward response of signals of any length (padded at the end as needed)."""
        u = np.asarray(u, dtype=float)
        lead, n_samples = u.shape[:-1], u.shape[-1]
        n, p, block = self.n, self.p, self.L
        rows = u.reshape(-1, n_samples)
        n_rows = rows.shape[0]
        state = initial_states(x0, lead, n)
        if n_samples == 0:
            return np.empty((*lead, p, 0)), state.reshape(*lead, n)
        padded_length = -(-n_samples // self.granule) * self.granule
        # Zeros after the end change no earlier output: the recursion is causal.
        padded = np.zeros((n_rows, padded_length))
        padded[:, :n_samples] = rows
        out, _, starts = self.run_rows(padded, state, Workspace())
        # State after the last real sample, from the start of the block that holds it.
        last = (n_samples - 1) // block
        rest = n_samples - last * block
        tail = padded[:, last * block:n_samples]
        end = starts[:, last] @ self.powers[rest].T + tail @ self.gather_for(rest)
        y = out.transpose(0, 2, 1, 3).reshape(n_rows, p, padded_length)[:, :, :n_samples]
        return y.reshape(*lead, p, n_samples), end.reshape(*lead, n)

    def gather_for(self, rest: int) -> np.ndarray:
        """``(rest, n)``: input sample ``i`` of a ``rest``-sample stretch to the state after it."""
        return self.matrices(False)["gather"][self.L - rest:]


def initial_states(x0: np.ndarray | None, lead: tuple[int, ...], n_states: int
                   ) -> np.ndarray:
    """``x0`` broadcast over signals of leading shape ``lead``, one row a signal.

    Returns ``(prod(lead), n_states)``, a new array; zeros where ``x0`` is None.
    """
    states = np.zeros((math.prod(lead), n_states))
    if x0 is not None:
        states += np.broadcast_to(np.asarray(x0, dtype=float),
                                  (*lead, n_states)).reshape(-1, n_states)
    return states


def free_response(system: DiscreteSystem, x0: np.ndarray, n_samples: int,
                  workspace: Workspace | None = None) -> np.ndarray:
    """Zero-input response ``C A^k x0`` of the first output, ``k = 0 .. n_samples - 1``.

    Block by block: the states at the block starts, ``(A^L)^b x0``, are filled by doubling
    (``[S, S (A^L)^m]``, ``log2(n_blocks)`` small products), and each block's outputs are
    then those states through ``C A^j``, ``j < L``: one product for the whole sequence. The
    states of only one sample in :data:`BLOCK` are formed, where a per-sample doubling
    would write (and read back) all ``n_states * n_samples`` of them.
    """
    n, block = system.n_states, BLOCK
    n_blocks = max(-(-n_samples // block), 1)
    work = Workspace() if workspace is None else workspace
    powers = _powers(system.A, block)  # A^0 .. A^L
    observe = system.C[0] @ powers[:block]  # (L, n): row j is C A^j
    starts = work.get("free_starts", (n_blocks, n))  # row b: (A^L)^b x0
    starts[0] = x0
    filled, step = 1, powers[block].T  # step = ((A^L)^filled)^T
    while filled < n_blocks:
        take = min(filled, n_blocks - filled)
        np.matmul(starts[:take], step, out=starts[filled:filled + take])
        filled += take
        step = step @ step
    out = work.get("free_out", (n_blocks, block))
    np.matmul(starts, observe.T, out=out)
    return out.reshape(-1)[:n_samples]

@lru_cache(maxsize=8)
def _lags(block: int) -> tuple[np.ndarray, np.ndarray]:
    """``max(j - i, 0)`` and ``j >= i`` for a block, built once per block length."""
    lag = np.arange(block)[None, :] - np.arange(block)[:, None]
    return np.clip(lag, 0, None), (lag >= 0).astype(float)


@lru_cache(maxsize=8)
def _gaps(group: int) -> tuple[np.ndarray, np.ndarray]:
    """``max(j - 1 - i, 0)`` and ``j > i`` for ``i < K``, ``j <= K``, built once per K."""
    gap = np.arange(group + 1)[None, :] - 1 - np.arange(group)[:, None]
    return np.clip(gap, 0, None), (gap >= 0).astype(float)


def _powers(a: np.ndarray, count: int) -> np.ndarray:
    """``A^0 .. A^count`` stacked, ``(count + 1, n, n)``, by doubling the stack.

    Each doubling is one 2-D product, the stacked powers as one tall matrix times the
    newest power: a batched ``matmul`` of small matrices would make one BLAS call each.
    """
    n = a.shape[0]
    powers = np.empty((count + 1, n, n))
    powers[0] = np.identity(n)
    filled, top = 1, a  # top = A^filled
    while filled <= count:
        take = min(filled, count + 1 - filled)
        np.matmul(powers[:take].reshape(take * n, n), top,
                  out=powers[filled:filled + take].reshape(take * n, n))
        filled += take
        top = powers[filled - 1] @ a if filled <= count else top
    return powers


def _accumulate(out: np.ndarray, observe: np.ndarray, states: np.ndarray) -> None:
    """``out += states.T @ observe`` in place, without a temporary of ``out``'s size.

    ``out`` (C-contiguous rows) is the Fortran array ``out.T`` to BLAS, so ``dgemm`` with
    ``beta = 1`` adds ``observe.T @ states`` into it directly; ``states`` is ``(n, rows)``.
    """
    result = scipy.linalg.blas.dgemm(1.0, observe.T, np.asfortranarray(states), beta=1.0,
                                     c=out.T, overwrite_c=True)
    if not np.shares_memory(result, out):  # BLAS worked on a copy: add it back
        out[...] = result.T


class FOHSystem:
    """A continuous single-input system simulated exactly for inputs linear between samples.

    Parameters
    ----------
    a, b, c, d : array_like
        Continuous-time matrices: ``(n, n)``, ``(n,)`` or ``(n, 1)``, ``(p, n)``, ``(p,)``.
    dt : float
        Sample interval in seconds.

    Notes
    -----
    The state in :meth:`simulate` is the physical state ``x``, as in
    ``control.forced_response``; internally it runs on ``xi = x - Bd1 u``.
    """

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                 dt: float) -> None:
        a = np.asarray(a, dtype=float)
        n = a.shape[0]
        c = np.asarray(c, dtype=float).reshape(-1, n)
        d = np.asarray(d, dtype=float).reshape(c.shape[0])
        disc = foh_discretise(a, np.asarray(b, dtype=float).reshape(n, 1), dt)
        self.discretisation = disc
        self.bd1 = disc.Bd1[:, 0]
        self.discrete = DiscreteSystem(disc.Ad, disc.Ad @ self.bd1 + disc.Bd0[:, 0], c,
                                       c @ self.bd1 + d)

    def shifted_state(self, x0: np.ndarray | None, u0: np.ndarray) -> np.ndarray:
        """The internal state ``xi[k] = x[k] - Bd1 u[k]`` (``x[k] = 0`` if ``x0`` is None).

        Streaming: run ``self.discrete.simulate(u_chunk, xi)`` and carry the returned
        ``xi`` to the next chunk. When the system changes between chunks (new gains),
        convert through the physical state:
        ``new.shifted_state(old.physical_state(xi, u_next), u_next)`` with ``u_next`` the
        first input of the next chunk.
        """
        xi = -np.asarray(u0, dtype=float)[..., None] * self.bd1
        return xi if x0 is None else xi + np.asarray(x0, dtype=float)

    def physical_state(self, xi: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The physical state ``x[k] = xi[k] + Bd1 u[k]`` at a sample whose input is ``u``."""
        return np.asarray(xi, dtype=float) + np.asarray(u, dtype=float)[..., None] * self.bd1

    def simulate(self, u: np.ndarray, x0: np.ndarray | None = None,
                 method: Literal["auto", "compiled", "blocks"] = "auto") -> np.ndarray:
        """Outputs ``(..., p, n_samples)`` for inputs ``u`` ``(..., n_samples)``.

        Parameters
        ----------
        u : numpy.ndarray
            Input samples along the last axis.
        x0 : numpy.ndarray, optional
            Initial physical state ``(..., n)``; zero (at rest) by default.
        method : {"auto", "compiled", "blocks"}
            The recursion, as in :meth:`DiscreteSystem.simulate`.
        """
        u = np.asarray(u, dtype=float)
        return self.discrete.simulate(u, self.shifted_state(x0, u[..., 0]), method)[0]
