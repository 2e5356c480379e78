"""``schedule``: the control engineer's answer, gain scheduling on road class and speed.

1. Base gains: ``nelder-mead`` on the problem with the whole budget (the static row of the
   table, and the gain file's starting gains).
2. Cells: every road class of the problem's randomisation times ``n_speeds`` speeds across
   its speed range. Each cell gets its own ``cell_drives`` training drives of that class at
   that speed (seeds from ``train_seed``, never the test's) and a bounded Nelder-Mead from
   the base gains on them with ``cell_budget`` evaluations (counted apart from the static
   budget: ``Result.info["cell_evaluations"]``).
3. The road class the runtime cannot be told: it is estimated from the measured
   accelerations, a least-squares fit of the class index on the window features (band RMS
   of each accelerometer, log10 speed) of the cells' training windows.
4. The policy (:class:`road_env.SchedulePolicy`) takes the nearest cell's gains (or
   interpolates them, ``interpolation="linear"``) in estimated class and speed every
   window; the runtime runs it from a gain file.
"""

from __future__ import annotations

import contextlib
from dataclasses import replace
from typing import Any

import numpy as np

from optimizers.base import BudgetExhausted, Optimizer, Problem
from optimizers.nelder_mead import NelderMead, nelder_mead
from optimizers.problem import TrainingObjective
from optimizers.registry import registry
from road_env.features import FeatureSpec, window_features
from road_env.policy import INTERPOLATIONS, SchedulePolicy
from road_env.roads import ISO_CLASSES

__all__ = ["GainSchedule"]

#: Domain-separation word of the cells' training seeds.
_CELL_WORD = 0x5C4E


@registry.register("schedule")
class GainSchedule(Optimizer):
    """Static gains per (road class, speed) cell, interpolated (see the module docstring).

    Parameters
    ----------
    n_speeds : int
        Speeds per class, evenly across the problem's speed range.
    cell_drives : int
        Training drives per cell.
    cell_s : float
        Seconds per cell drive (short drives of one condition overfit: measured, 4 x 6 s
        cells scored worse on held-out drives than the one base pair).
    cell_budget : int
        Penalty evaluations (on the cell's drives) per cell.
    window_s : float
        Decision window, s.
    interpolation : {"nearest", "linear"}
        Between cells. Nearest by default: bilinear interpolation of log gains was measured
        far worse (window penalty 0.131 against 0.050 on the quick problem's changing
        drives; the one static pair 0.055), because good gains lie on a curved G-H ridge
        and a straight line between two cells' gains leaves it.
    """

    trains_policy = True

    def __init__(self, n_speeds: int = 3, cell_drives: int = 8, cell_s: float = 10.0,
                 cell_budget: int = 40, window_s: float = 1.0,
                 interpolation: str = "nearest") -> None:
        super().__init__(n_speeds=n_speeds, cell_drives=cell_drives, cell_s=float(cell_s),
                         cell_budget=cell_budget, window_s=window_s,
                         interpolation=interpolation)
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"schedule: interpolation must be one of {list(INTERPOLATIONS)}, "
                             f"got {interpolation!r}")
        if not float(cell_s) > 3:
            raise ValueError(f"schedule: cell_s must exceed 3 s (2 s of transient and 0.5 s "
                             f"of tail are not scored), got {cell_s!r}")
        self.check_positive_ints("n_speeds", "cell_drives", "cell_budget")
        if not float(window_s) > 0:
            raise ValueError(f"schedule: window_s must be positive, got {window_s!r}")
        self._cell_evaluations = 0

    def _settings(self, problem: Problem):
        objective = problem.objective
        if not isinstance(objective, TrainingObjective):
            raise ValueError("schedule tunes cells on drives drawn from the problem's "
                             "settings: the objective must be an "
                             "optimizers.problem.TrainingObjective")
        return objective.settings

    def cell_settings(self, settings: Any, index: int, road_class: str, speed: float):
        """The problem of one cell: its class, its speed, its own training drives."""
        seed = int(np.random.SeedSequence([settings.train_seed, _CELL_WORD, index])
                   .generate_state(1)[0])
        if seed == settings.test_seed:
            seed += 1
        randomisation = replace(settings.randomisation, road_classes=(road_class,),
                                speed_range=(speed, speed))
        return settings.with_(randomisation=randomisation, n_roads=self.options["cell_drives"],
                              duration=self.options["cell_s"], train_seed=seed)

    def search(self, problem: Problem, seed: int) -> SchedulePolicy:
        settings = self._settings(problem)
        with contextlib.suppress(BudgetExhausted):
            NelderMead().search(problem, seed)
        base = problem.best_unit
        classes = list(settings.randomisation.road_classes)
        classes.sort(key=ISO_CLASSES.index)
        low, high = settings.randomisation.speed_range
        speeds = np.linspace(low, high, self.options["n_speeds"]) if high > low else np.array(
            [low])
        spec = FeatureSpec()
        table = np.empty((len(classes), speeds.size, problem.dimension))
        inputs, targets = [], []
        self._cell_evaluations = 0
        for i, road_class in enumerate(classes):
            for j, speed in enumerate(speeds):
                cell = self.cell_settings(settings, i * speeds.size + j, road_class, speed)
                penalty = cell.penalty(cell.training_roads())
                cell_problem = Problem(problem.bounds, penalty.batch)
                cell_problem.start(self.options["cell_budget"])
                with contextlib.suppress(BudgetExhausted):
                    nelder_mead(cell_problem, base, step=0.1, xatol=1e-3, fatol=1e-7)
                self._cell_evaluations += cell_problem.evaluations
                table[i, j] = cell_problem.best_unit
                road_set = penalty.road_set
                n = round(self.options["window_s"] * road_set.fs)
                for measured in road_set.measured:
                    for start in range(0, measured.shape[-1] - n + 1, n):
                        f = window_features(spec, measured[:, start:start + n], road_set.fs,
                                            speed, np.empty(0))
                        inputs.append(np.append(f[:-1], np.log10(max(speed, 0.1))))
                        targets.append(ISO_CLASSES.index(road_class))
        x = np.column_stack([np.asarray(inputs), np.ones(len(inputs))])
        coefficients, *_ = np.linalg.lstsq(x, np.asarray(targets, dtype=float), rcond=None)
        grid = np.array([ISO_CLASSES.index(c) for c in classes], dtype=float)
        return SchedulePolicy(features=spec, bounds=problem.bounds,
                              window_s=self.options["window_s"],
                              class_weights=coefficients[:-1], class_bias=coefficients[-1],
                              class_grid=grid, speed_grid=speeds, table=table,
                              interpolation=self.options["interpolation"])

    def info(self, problem: Problem) -> dict:
        return {"options": dict(self.options), "cell_evaluations": self._cell_evaluations}
