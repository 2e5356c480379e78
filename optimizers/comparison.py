"""The result of ``python -m optimizers.compare``: every run, and the rows of its tables.

:class:`Comparison` holds the runs (by optimiser, with their test scores) and turns them
into the rows of the two tables as plain dicts (:meth:`Comparison.rows`,
:meth:`Comparison.adaptive_rows`), which :mod:`optimizers.reporting` formats and writes.
A row is a dict keyed by column name; a row that lacks a column (a reference, say, has no
gains) leaves it out or sets it to NaN or None, and every table shows "-" there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from optimizers.adaptive import DEFAULT_TEST_DRIVES, DEFAULT_TEST_DURATION_S, AdaptiveScore
from optimizers.base import Result
from optimizers.problem import ProblemSettings, TestScore
from optimizers.reference import ReferenceScore
from optimizers.structures import Structures

__all__ = ["NEAR_BEST", "ORACLE_NAME", "REFERENCE_NAME", "VERY_NEAR_BEST", "Comparison",
           "Lead", "OracleScore", "Run", "paired_lead"]

#: Name of the Kalman smoother's reference row.
REFERENCE_NAME = "kalman-smoother (reference)"
#: Name of the hindsight oracle's row of the changing-drive table.
ORACLE_NAME = "oracle (hindsight)"
#: Within this fraction of the best penalty any run found counts as "there".
NEAR_BEST = 0.01
#: A finer mark: where methods differ when every one gets within 1 % quickly.
VERY_NEAR_BEST = 0.001



@dataclass(frozen=True)
class Lead:
    """How far the winner is ahead of the next method, drive by drive on the test drives."""

    #: The next method (lowest mean test penalty after the winner, other gains).
    runner_up: str
    #: ``1 - winner / runner_up`` of the mean test penalties.
    relative: float
    #: One-sided p-value of the Wilcoxon signed-rank test that the winner is lower drive
    #: by drive (each drive's penalty averaged over seeds); 1 when they are all equal.
    p_value: float
    n_drives: int


def paired_lead(winner: np.ndarray, other: np.ndarray) -> tuple[float, float]:
    """``(relative lead, p-value)`` of per-drive penalties ``winner`` over ``other``.

    The test drives are shared, so the differences are paired; the one-sided Wilcoxon
    signed-rank test asks whether ``winner`` is lower drive by drive, without assuming the
    differences normal (a drive's penalty is a ratio, skewed). A lower mean carried by one
    drive, against higher penalties on most, is no lead (p near 1).
    """
    from scipy.stats import wilcoxon

    winner, other = np.asarray(winner, dtype=float), np.asarray(other, dtype=float)
    relative = 1.0 - float(np.mean(winner)) / float(np.mean(other))
    differences = other - winner
    if not np.any(differences):
        return relative, 1.0
    return relative, float(wilcoxon(differences, alternative="greater").pvalue)


@dataclass(frozen=True)
class Run:
    """One optimiser run, its test score and its score on the held-out changing drives."""

    result: Result
    test: TestScore
    adaptive: AdaptiveScore | None = None
    #: For a policy: its typical static gains held constant on the same drives, the
    #: control that separates what adaptation gains from what the training metric does.
    adaptive_constant: AdaptiveScore | None = None
    #: The gains on a bound, and whether it binds (``compare.bound_marks``); "" if none.
    bounds: str = ""
    #: For a policy: how many of the gain sets it chooses among lie on a bound
    #: (``compare.gain_set_marks``); "" if none.
    gain_set_bounds: str = ""


@dataclass(frozen=True)
class OracleScore:
    """Hindsight-best grid gains per window on the changing drives
    (:meth:`optimizers.adaptive.AdaptiveTest.score_oracle`)."""

    score: AdaptiveScore
    #: The grid's centre: the best static gains on the changing drives.
    base: np.ndarray
    grid_size: int
    #: Seconds it took (every grid gain over every drive).
    seconds: float
    #: Of ``grid_size``, the gain sets of the policies (their cells or choices).
    policy_sets: int = 0


@dataclass
class Comparison:
    """All runs of a comparison, by optimiser (in the order asked)."""

    settings: ProblemSettings
    budget: int
    seeds: tuple[int, ...]
    runs: dict[str, list[Run]]
    wall_time: float
    adaptive_test: tuple[int, float] = (DEFAULT_TEST_DRIVES, DEFAULT_TEST_DURATION_S)
    #: The Kalman RTS smoother on the same test drives (:mod:`optimizers.reference`).
    reference: ReferenceScore | None = None
    #: Hindsight-best grid gains per window on the changing drives (None: no static row).
    oracle: OracleScore | None = None
    #: With both accelerometers: the tyre-force recovery and the calibrated cars on the
    #: same test drives (:mod:`optimizers.structures`); None otherwise.
    structures: Structures | None = None

    @property
    def best_training_penalty(self) -> float:
        return min(run.result.penalty for runs in self.runs.values() for run in runs)

    def best_run(self, name: str) -> Run:
        """The run of ``name`` with the lowest *training* penalty (gains chosen on training)."""
        return min(self.runs[name], key=lambda run: run.result.penalty)

    def mean_test(self, name: str) -> float:
        """``name``'s test penalty (its static gains), mean over seeds."""
        return float(np.mean([r.test.penalty for r in self.runs[name]]))

    @property
    def winner(self) -> str:
        """The optimiser with the lowest mean test penalty over seeds (static gains)."""
        return min(self.runs, key=self.mean_test)

    def per_drive_test(self, name: str) -> np.ndarray:
        """Test penalty of each test drive, mean over ``name``'s seeds."""
        return np.mean([r.test.per_road for r in self.runs[name]], axis=0)

    @property
    def lead(self) -> Lead | None:
        """The winner's lead over the next method with other gains (policies share their
        base gains with nelder-mead, so equal rows are passed over); None if none."""
        winner = self.winner
        ours = self.per_drive_test(winner)
        others = sorted((n for n in self.runs if n != winner), key=self.mean_test)
        for name in others:
            theirs = self.per_drive_test(name)
            if theirs.shape == ours.shape and not np.array_equal(theirs, ours):
                relative, p_value = paired_lead(ours, theirs)
                return Lead(name, relative, p_value, ours.size)
        return None

    def _adaptive_mean(self, name: str) -> float:
        return float(np.mean([r.adaptive.penalty for r in self.runs[name]]))

    @property
    def policy_names(self) -> tuple[str, ...]:
        """Optimisers whose result is an adaptive policy."""
        return tuple(n for n, runs in self.runs.items() if runs[0].result.is_policy)

    @property
    def best_static_adaptive(self) -> str | None:
        """The static optimiser with the lowest mean penalty on the changing drives."""
        static = [n for n in self.runs if n not in self.policy_names]
        return min(static, key=self._adaptive_mean) if static else None

    def adaptive_per_drive(self, name: str) -> np.ndarray:
        """Mean window penalty of each held-out changing drive, mean over ``name``'s seeds."""
        return np.mean([r.adaptive.per_drive for r in self.runs[name]], axis=0)

    def adaptive_paired(self, name: str, other: str) -> tuple[int, float]:
        """On how many changing drives ``name`` is lower than ``other``, and the one-sided
        p-value that it is lower drive by drive (:func:`paired_lead`)."""
        ours, theirs = self.adaptive_per_drive(name), self.adaptive_per_drive(other)
        return int(np.sum(ours < theirs)), paired_lead(ours, theirs)[1]

    def policy_gain(self, name: str) -> float | None:
        """How much lower (fraction) policy ``name``'s mean penalty on the changing drives is
        than the best static gains' (negative: it falls short), or None without both."""
        best = self.best_static_adaptive
        if best is None or name not in self.policy_names:
            return None
        return 1.0 - self._adaptive_mean(name) / self._adaptive_mean(best)

    @property
    def policy_wins(self) -> str | None:
        """The policy optimiser that beats every static one on the changing drives, if any."""
        gains = {n: self.policy_gain(n) for n in self.policy_names}
        winners = [n for n, g in gains.items() if g is not None and g > 0]
        return max(winners, key=lambda n: gains[n]) if winners else None

    def adaptive_rows(self) -> list[dict]:
        """The second table: every method on the held-out changing drives."""
        rows = []

        def row(name: str, mode: str, scores: list[AdaptiveScore]) -> dict:
            penalties = np.array([s.penalty for s in scores])
            return {
                "optimizer": name,
                "mode": mode,
                "window_penalty_mean": float(penalties.mean()),
                "window_penalty_std": (float(penalties.std(ddof=1)) if penalties.size > 1
                                       else 0.0),
                "relative_rms_pct": float(np.mean([s.relative_rms_percent for s in scores])),
                "unstable_drives": int(sum(s.unstable for s in scores)),
                "drives": self.adaptive_test[0],
                "seeds": len(scores),
            }

        for name, runs in self.runs.items():
            if name in self.policy_names:
                rows.append(row(name, "adaptive policy", [r.adaptive for r in runs]))
                rows.append(row(f"{name} base gains", "constant gains (control)",
                                [r.adaptive_constant for r in runs]))
            else:
                rows.append(row(name, "constant gains", [r.adaptive for r in runs]))
        if self.oracle is not None:
            rows.append(row(ORACLE_NAME, "best grid gains/window", [self.oracle.score])
                        | {"window_penalty_std": math.nan, "seeds": 0})
        return rows

    def oracle_capture(self, name: str) -> float | None:
        """Fraction of the oracle's improvement over the best static gains that ``name``'s
        mean window penalty captures (1: all of it, 0: none, negative: worse than the best
        static gains), or None without an oracle that improves on them."""
        best = self.best_static_adaptive
        if self.oracle is None or best is None or name not in self.runs:
            return None
        reach = self._adaptive_mean(best) - self.oracle.score.penalty
        if not reach > 0:
            return None
        return (self._adaptive_mean(best) - self._adaptive_mean(name)) / reach

    def adaptation_gain(self, name: str) -> float | None:
        """How much lower (fraction) policy ``name``'s mean window penalty is than that of
        its own base gains held constant (negative: adapting hurts)."""
        if name not in self.policy_names:
            return None
        runs = self.runs[name]
        return 1.0 - (np.mean([r.adaptive.penalty for r in runs])
                      / np.mean([r.adaptive_constant.penalty for r in runs]))

    def rows(self) -> list[dict]:
        """The table: one row per optimiser."""
        best_penalty = self.best_training_penalty
        names = self.settings.bounds.names
        rows = []
        for name, runs in self.runs.items():
            test = np.array([r.test.penalty for r in runs])
            best = self.best_run(name)
            row = {
                "optimizer": name,
                "test_penalty_mean": float(test.mean()),
                "test_penalty_std": float(test.std(ddof=1)) if test.size > 1 else 0.0,
                "relative_rms_pct": float(np.mean([r.test.relative_rms_percent for r in runs])),
                "frequency_penalty": float(np.mean([r.test.frequency_penalty for r in runs])),
                "iri_error_pct": float(np.mean([r.test.iri_error_percent for r in runs])),
                "train_penalty_mean": float(np.mean([r.result.penalty for r in runs])),
                "evaluations": int(np.mean([r.result.evaluations for r in runs])),
                **_evaluations_to(runs, best_penalty * (1.0 + NEAR_BEST), "1pct"),
                **_evaluations_to(runs, best_penalty * (1.0 + VERY_NEAR_BEST), "0.1pct"),
                "wall_time_s": float(np.mean([r.result.wall_time for r in runs])),
                "seeds": len(runs),
            }
            row.update({key: float(v) for key, v in zip(names, best.result.gains, strict=True)})
            row["at_bounds"] = best.bounds
            row["gain_sets_at_bounds"] = best.gain_set_bounds
            rows.append(row)
        if self.structures is not None and rows:
            for structure in self.structures.rows:
                test = structure.test
                row = dict.fromkeys(rows[0], math.nan)
                row.update({"optimizer": structure.name, "test_penalty_mean": test.penalty,
                            "test_penalty_std": math.nan,
                            "relative_rms_pct": test.relative_rms_percent,
                            "frequency_penalty": test.frequency_penalty,
                            "iri_error_pct": test.iri_error_percent, "evaluations": 0,
                            "evals_to_1pct": None, "reached_1pct": "-",
                            "evals_to_0.1pct": None, "reached_0.1pct": "-",
                            "seeds": 0, "at_bounds": "", "gain_sets_at_bounds": "",
                            "check_penalty": structure.check_penalty})
                if structure.method == "observer":
                    row.update({key: float(v) for key, v in
                                zip(names, structure.parameters, strict=True)})
                rows.append(row)
        if self.reference is not None and rows:
            ref = self.reference
            row = dict.fromkeys(rows[0], math.nan)
            row.update({"optimizer": REFERENCE_NAME, "test_penalty_mean": ref.penalty,
                        "test_penalty_std": math.nan,
                        "relative_rms_pct": ref.relative_rms_percent,
                        "iri_error_pct": ref.iri_error_percent, "evaluations": 0,
                        "evals_to_1pct": None, "reached_1pct": "-",
                        "evals_to_0.1pct": None, "reached_0.1pct": "-",
                        "seeds": 0, "at_bounds": "", "gain_sets_at_bounds": ""})
            rows.append(row)
        return rows


    @property
    def rank_correlation(self) -> float:
        """Spearman correlation of training and test penalties over every run's static
        gains: whether the training ranking predicts the test ranking (NaN with < 3 runs)."""
        from scipy.stats import spearmanr

        pairs = np.array([(r.result.penalty, r.test.penalty)
                          for runs in self.runs.values() for r in runs])
        if len(pairs) < 3 or np.ptp(pairs[:, 0]) == 0 or np.ptp(pairs[:, 1]) == 0:
            return math.nan
        return float(spearmanr(pairs[:, 0], pairs[:, 1])[0])

    def run_rows(self) -> list[dict]:
        """One row per run (optimiser and seed), for ``runs.csv``."""
        names = self.settings.bounds.names
        rows = []
        for name, runs in self.runs.items():
            for run in runs:
                r = run.result
                rows.append({
                    "optimizer": name, "seed": r.seed, "train_penalty": r.penalty,
                    "test_penalty": run.test.penalty,
                    "relative_rms_pct": run.test.relative_rms_percent,
                    "frequency_penalty": run.test.frequency_penalty,
                    "evaluations": r.evaluations, "wall_time_s": r.wall_time,
                    **{key: float(v) for key, v in zip(names, r.gains, strict=True)},
                    "adaptive_window_penalty": run.adaptive.penalty,
                    "adaptive_relative_rms_pct": run.adaptive.relative_rms_percent,
                })
        return rows


def _evaluations_to(runs: Sequence[Run], target: float, label: str) -> dict:
    """Median over seeds of the evaluations to reach ``target``, and how many seeds did."""
    reached = [run.result.evaluations_to_reach(target) for run in runs]
    hits = [n for n in reached if n is not None]
    return {f"evals_to_{label}": int(np.median(hits)) if hits else None,
            f"reached_{label}": f"{len(hits)}/{len(runs)}"}

