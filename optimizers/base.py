"""The interface every optimiser plug-in implements.

A :class:`Problem` is the gain-selection problem as an optimiser sees it: bounds in
physical gains (:class:`road_env.GainBounds`) and a batched objective, a population
``(P, d)`` of physical gains in, ``(P,)`` penalties out. During a run it also counts the
evaluations, refuses to go over the budget, and keeps the best-so-far history, so no plug-in
has to do that bookkeeping (or can get it wrong).

An :class:`Optimizer` searches the log-scaled unit box ``[-1, 1]^d`` (where one step means
the same relative change of every gain) and reports physical gains. A plug-in implements one
method, :meth:`Optimizer.search`; :meth:`Optimizer.optimize` wraps it with the budget, the
clock and the :class:`Result`.
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from road_env.gains import GainBounds, _LogBox

__all__ = [
    "BatchObjective",
    "BudgetExhausted",
    "Optimizer",
    "Problem",
    "Progress",
    "Result",
]

#: A batched objective: physical gains ``(P, d)`` -> penalties ``(P,)``. To run on an
#: executor it must pickle (a module-level function, or an object such as
#: :class:`optimizers.problem.TrainingObjective` that pickles as its settings).
BatchObjective = Callable[[np.ndarray], np.ndarray]

#: Progress callback: ``progress(evaluations_used, best_penalty_so_far)`` after every batch.
Progress = Callable[[int, float], None]


class BudgetExhausted(RuntimeError):
    """Raised by :meth:`Problem.evaluate` when a batch would go over the budget.

    Optimisers that control their batch size never see it; the ones that call the objective
    from inside a library (scipy's Nelder-Mead) let it end the library's loop.
    """


class Problem:
    """Gain selection as an optimiser sees it.

    Parameters
    ----------
    bounds : GainBounds or TyreForceBounds
        Physical bounds of ``[G, H...]`` (or the tyre-force ``[a, b, leak]``) and the
        log-scaled unit box.
    objective : callable
        Physical gains ``(P, d)`` -> penalties ``(P,)``, deterministic (the same gains give
        the same penalty whatever the batch or the process).
    chunk_size : int, optional
        Candidates per task when an executor is used. Default: the batch split evenly in
        ``4 * workers`` tasks when the executor tells its worker count, else 8 per task.
    name : str
        Shown in reports.

    Notes
    -----
    A problem is reusable: :meth:`start` (called by :meth:`Optimizer.optimize`) resets the
    counter and the history. It is not reentrant: one run at a time.
    """

    def __init__(self, bounds: GainBounds, objective: BatchObjective, *,
                 chunk_size: int | None = None, name: str = "") -> None:
        if not isinstance(bounds, _LogBox):
            raise ValueError(f"bounds must be a log-scaled box such as road_env.GainBounds, "
                             f"got {type(bounds).__name__}")
        if not callable(objective):
            raise ValueError(f"objective must be callable, got {type(objective).__name__}")
        if chunk_size is not None and (not isinstance(chunk_size, int) or chunk_size < 1):
            raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
        self.bounds = bounds
        self.objective = objective
        self.chunk_size = chunk_size
        self.name = name
        self.start(budget=0)

    # -- the run -------------------------------------------------------------------------
    def start(self, budget: int, executor: Executor | None = None,
              progress: Progress | None = None) -> None:
        """Begin a run: zero evaluations, an empty history, this budget."""
        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
            raise ValueError(f"budget must be a non-negative integer, got {budget!r}")
        self.budget = int(budget)
        self.executor = executor
        self.progress = progress
        self._units: list[np.ndarray] = []
        self._penalties: list[np.ndarray] = []
        self._evaluations = 0
        self._best_penalty = math.inf
        self._best_unit: np.ndarray | None = None

    @property
    def dimension(self) -> int:
        return self.bounds.dimension

    @property
    def evaluations(self) -> int:
        """Evaluations used so far in this run."""
        return self._evaluations

    @property
    def remaining(self) -> int:
        """Evaluations left in the budget."""
        return self.budget - self._evaluations

    @property
    def best_penalty(self) -> float:
        return self._best_penalty

    @property
    def best_unit(self) -> np.ndarray | None:
        """Best point so far in the unit box (``None`` before the first evaluation)."""
        return None if self._best_unit is None else self._best_unit.copy()

    @property
    def best_gains(self) -> np.ndarray | None:
        """Best physical gains so far."""
        return None if self._best_unit is None else self.bounds.to_physical(self._best_unit)

    @property
    def penalties(self) -> np.ndarray:
        """Every penalty of this run, in evaluation order."""
        return np.concatenate(self._penalties) if self._penalties else np.empty(0)

    @property
    def points(self) -> np.ndarray:
        """Every evaluated unit-box point of this run, ``(evaluations, d)``."""
        if not self._units:
            return np.empty((0, self.dimension))
        return np.concatenate(self._units)

    @property
    def history(self) -> np.ndarray:
        """Best penalty after each evaluation, ``(evaluations,)`` (non-increasing)."""
        return np.minimum.accumulate(self.penalties)

    # -- evaluation ----------------------------------------------------------------------
    def evaluate_unit(self, unit: np.ndarray) -> np.ndarray:
        """Penalties of points of the unit box (clipped into it), counted against the budget.

        Parameters
        ----------
        unit : array_like
            ``(P, d)``, or ``(d,)`` for one point (then a ``(1,)`` array comes back).

        Raises
        ------
        BudgetExhausted
            If ``P`` exceeds :attr:`remaining`; nothing is evaluated then.
        """
        unit = np.asarray(unit, dtype=float)
        if unit.ndim == 1:
            unit = unit[None, :]
        if unit.ndim != 2 or unit.shape[1] != self.dimension:
            raise ValueError(f"a population must have shape (P, {self.dimension}) "
                             f"({', '.join(self.bounds.names)}), got {unit.shape}")
        if not np.all(np.isfinite(unit)):
            raise ValueError("a population must be finite")
        n = unit.shape[0]
        if n > self.remaining:
            raise BudgetExhausted(f"{n} evaluations asked with {self.remaining} of "
                                  f"{self.budget} left")
        if n == 0:
            return np.empty(0)
        unit = np.clip(unit, -1.0, 1.0)
        penalties = self._run_objective(self.bounds.to_physical(unit))
        if penalties.shape != (n,) or not np.all(np.isfinite(penalties)):
            raise ValueError(f"the objective must return {n} finite penalties, "
                             f"got shape {penalties.shape}")
        self._units.append(unit)
        self._penalties.append(penalties)
        self._evaluations += n
        i = int(np.argmin(penalties))
        if penalties[i] < self._best_penalty:
            self._best_penalty = float(penalties[i])
            self._best_unit = unit[i].copy()
        if self.progress is not None:
            self.progress(self._evaluations, self._best_penalty)
        return penalties

    def evaluate(self, gains: np.ndarray) -> np.ndarray:
        """Penalties of physical gains ``(P, d)`` (mapped into the unit box and back)."""
        return self.evaluate_unit(self.bounds.to_unit(gains))

    def _run_objective(self, gains: np.ndarray) -> np.ndarray:
        if self.executor is None:
            return np.asarray(self.objective(gains), dtype=float).reshape(-1)
        chunks = np.array_split(gains, max(1, -(-len(gains) // self._chunk(len(gains)))))
        # Submit every chunk, then collect in order: results do not depend on who ran what.
        futures = [self.executor.submit(self.objective, chunk) for chunk in chunks]
        return np.concatenate([np.asarray(f.result(), dtype=float).reshape(-1)
                               for f in futures])

    def _chunk(self, n: int) -> int:
        if self.chunk_size is not None:
            return self.chunk_size
        workers = getattr(self.executor, "_max_workers", None)
        if isinstance(workers, int) and workers > 0:
            return max(1, -(-n // (4 * workers)))
        return 8


@dataclass(frozen=True)
class Result:
    """Outcome of one optimiser run.

    Attributes
    ----------
    optimizer : str
        Registered name of the optimiser.
    seed : int
        Seed of the run.
    gains : numpy.ndarray
        Best static physical gains ``[G, H...]`` found (for a policy, the static gains
        that go beside it).
    penalty : float
        Training penalty of ``gains``.
    evaluations : int
        Penalty evaluations used.
    budget : int
        Penalty evaluations allowed.
    wall_time : float
        Seconds.
    history : numpy.ndarray
        Best penalty after each evaluation, ``(evaluations,)``; evaluation ``k`` (1-based)
        is ``history[k - 1]``.
    policy : object, optional
        A trained adaptive-gain policy, for optimisers whose result is one (``rl``).
    info : dict
        Anything else the optimiser reports (restarts, generations, options).
    """

    optimizer: str
    seed: int
    gains: np.ndarray
    penalty: float
    evaluations: int
    budget: int
    wall_time: float
    history: np.ndarray = field(repr=False)
    policy: Any = None
    info: dict = field(default_factory=dict)

    @property
    def is_policy(self) -> bool:
        return self.policy is not None

    def evaluations_to_reach(self, target: float) -> int | None:
        """First evaluation (1-based) at which the best penalty is ``<= target``, or None."""
        hits = np.flatnonzero(self.history <= target)
        return int(hits[0]) + 1 if hits.size else None


class Optimizer(abc.ABC):
    """Base class of optimiser plug-ins.

    Subclass it, implement :meth:`search`, and register the class with
    ``@registry.register("name")`` (:mod:`optimizers.registry`). Keyword options go to
    ``__init__`` and are kept in :attr:`options` for reports.

    Examples
    --------
    >>> import numpy as np
    >>> from optimizers.base import Optimizer, Problem
    >>> from road_env import GainBounds
    >>> class Centre(Optimizer):
    ...     def search(self, problem, seed):
    ...         problem.evaluate_unit(np.zeros((1, problem.dimension)))
    >>> problem = Problem(GainBounds("sprung"), lambda g: np.log(g).sum(axis=1) ** 2)
    >>> Centre().optimize(problem, budget=1, seed=0).gains.round(3)
    array([10.   , 31.623])
    """

    #: The registered name (set by the registry).
    name: ClassVar[str] = ""
    #: Whether the result is a trained policy (``rl``) rather than static gains: such a
    #: plug-in may need more than a batched objective (the problem's settings) and budgets
    #: its training in its own units.
    trains_policy: ClassVar[bool] = False
    #: The fewest free gains the plug-in can search (``cmaes``: 2; pycma has no 1-D mode).
    min_dimension: ClassVar[int] = 1

    def __init__(self, **options: Any) -> None:
        self.options = options
        #: ``training_progress(steps_done, steps_total)``, called now and then by plug-ins
        #: whose work is not only penalty evaluations (``rl``: its training timesteps), so
        #: progress can show it; ``None``: not called.
        self.training_progress: Callable[[int, int], None] | None = None

    def check_positive_ints(self, *names: str) -> None:
        """ValueError naming the plug-in and the option unless each option of ``names``
        is a positive integer (``True`` is not one)."""
        for name in names:
            value = self.options[name]
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{self.name}: {name} must be a positive integer, "
                                 f"got {value!r}")

    def training_steps(self) -> int:
        """Steps of work besides penalty evaluations in one run (``rl``: timesteps); 0."""
        return 0

    @abc.abstractmethod
    def search(self, problem: Problem, seed: int) -> Any:
        """Search ``problem`` through :meth:`Problem.evaluate_unit` until done or out of budget.

        Parameters
        ----------
        problem : Problem
            Counts evaluations and keeps the best; :attr:`Problem.remaining` is the budget
            left. Going over it raises :class:`BudgetExhausted`, which ends the search.
        seed : int
            The only source of randomness of the run.

        Returns
        -------
        object or None
            A policy, for optimisers whose result is one; ``None`` for static gains.
        """

    def optimize(self, problem: Problem, budget: int, seed: int,
                 executor: Executor | None = None, progress: Progress | None = None) -> Result:
        """Run the search with a budget of penalty evaluations.

        Parameters
        ----------
        problem : Problem
            The problem (reset at the start of the run).
        budget : int
            Penalty evaluations allowed, at least 1.
        seed : int
            Non-negative integer; the same seed gives the same result.
        executor : concurrent.futures.Executor, optional
            Where populations are evaluated; in this process when omitted.
        progress : callable, optional
            ``progress(evaluations, best_penalty)`` after every batch.
        """
        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 1:
            raise ValueError(f"budget must be a positive integer, got {budget!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        problem.start(int(budget), executor, progress)
        started = time.perf_counter()
        try:
            policy = self.search(problem, int(seed))
        except BudgetExhausted:
            policy = None
        wall_time = time.perf_counter() - started
        if problem.best_gains is None:
            raise RuntimeError(f"optimiser {self.name or type(self).__name__!r} evaluated "
                               f"nothing")
        return Result(optimizer=self.name or type(self).__name__, seed=int(seed),
                      gains=problem.best_gains, penalty=problem.best_penalty,
                      evaluations=problem.evaluations, budget=int(budget),
                      wall_time=wall_time, history=problem.history, policy=policy,
                      info=self.info(problem))

    def info(self, problem: Problem) -> dict:
        """Extra facts about the finished run for :attr:`Result.info` (options by default)."""
        return {"options": dict(self.options)}
