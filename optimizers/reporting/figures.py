"""Figures of a comparison (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from optimizers.base import Result
from optimizers.problem import TestScorer
from road_env.observer import RecoveryObserver
from road_env.statespace import quarter_car_model
from road_env.tyre_force import TyreForceRecovery

if TYPE_CHECKING:
    from optimizers.comparison import Comparison

__all__ = ["plot_convergence", "plot_frequency_response", "plot_recovery", "write_figures"]


def _padded(history: np.ndarray, length: int) -> np.ndarray:
    out = np.full(length, np.nan)
    out[:history.size] = history
    return out


def plot_convergence(runs: Mapping[str, Sequence[Result]], path: Path) -> Path:
    """Best training penalty against evaluations, median over seeds with the seeds' range.

    The right panel shows the excess over the best penalty any run found, which is where
    methods differ when the penalties themselves agree to three digits.
    """
    best = min(r.penalty for results in runs.values() for r in results)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for name, results in runs.items():
        length = max(r.history.size for r in results)
        curves = np.vstack([_padded(r.history, length) for r in results])
        evaluations = np.arange(1, length + 1)
        for axis, values in ((left, curves), (right, curves / best - 1.0)):
            median = np.nanmedian(values, axis=0)
            (line,) = axis.plot(evaluations, median, label=name)
            if len(results) > 1:
                axis.fill_between(evaluations, np.nanmin(values, axis=0),
                                  np.nanmax(values, axis=0), color=line.get_color(), alpha=0.15)
    left.set(xlabel="penalty evaluations", ylabel="best training penalty", yscale="log",
             title="best penalty so far (median, range over seeds)")
    right.set(xlabel="penalty evaluations", ylabel="best penalty / best of all runs - 1",
              yscale="log", title="excess over the best penalty found")
    right.axhline(0.01, color="0.4", linestyle=":", linewidth=1)
    right.annotate("1 %", (1, 0.01), color="0.4", va="bottom")
    # Runs that found the overall best reach 0, which a log axis drops; floor it.
    right.set_ylim(bottom=max(right.get_ylim()[0], 1e-7))
    left.legend()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_recovery(scorer: TestScorer, name: str, gains: np.ndarray, path: Path,
                  road: int | None = None) -> Path:
    """True against recovered road (both high-passed) on a held-out test drive.

    The drive shown is the one whose error is the median of the test set, unless ``road``
    says which.
    """
    gains = np.asarray(gains, dtype=float)
    score = scorer.score(gains)
    if road is None:
        road = int(np.argsort(score.per_road)[len(score.per_road) // 2])
    road_set = scorer.penalty.road_set
    true = scorer.true_highpassed()[road]
    recovered = scorer.recovered_highpassed(gains)[road]
    time = np.arange(true.size) / road_set.fs
    window = scorer.penalty.window
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True,
                                      constrained_layout=True, height_ratios=(2, 1))
    top.plot(time[window], 1e3 * true[window], label="true road (high-passed)", linewidth=1)
    top.plot(time[window], 1e3 * recovered[window], label="recovered road (high-passed)",
             linewidth=1, alpha=0.85)
    top.set(ylabel="elevation, mm",
            title=f"{name}: test drive {road} (class {road_set.classes[road]}, "
                  f"{road_set.speeds[road]:.1f} m/s), relative RMS error "
                  f"{100 * np.sqrt(score.per_road[road]):.1f} %")
    top.legend(loc="upper right")
    bottom.plot(time[window], 1e3 * (recovered - true)[window], color="C3", linewidth=0.8)
    bottom.set(xlabel="time, s", ylabel="error, mm")
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_frequency_response(gains_by_name: Mapping[str, np.ndarray], car, sensors: str,
                            fs: float, marks_hz: Sequence[float], path: Path,
                            highpass_hz: float | None = None,
                            method: str = "observer") -> Path:
    """``|T(j 2 pi f)|`` road to recovered road, on the nominal car, for each optimiser.

    Down to 1 mHz: the observer's slow mode (set by ``G`` and ``H``) lies far below the
    high-pass, where the time-domain penalty cannot see it. With ``method="tyre-force"``
    the gains are ``[a, b, leak]`` of :class:`road_env.TyreForceRecovery`.
    """
    model = quarter_car_model(car, sensors)
    frequencies = np.logspace(-3, np.log10(fs / 2), 600)
    fig, axis = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for name, gains in gains_by_name.items():
        gains = np.asarray(gains, dtype=float)
        if method == "tyre-force":
            response = TyreForceRecovery.from_parameters(gains).frequency_response(
                frequencies, model)
        else:
            response = RecoveryObserver(model, gains[0], gains[1:]).frequency_response(
                frequencies)
        axis.loglog(frequencies, np.abs(response), label=name)
    axis.axhline(1.0, color="0.3", linestyle="--", linewidth=1)
    for f in marks_hz:
        axis.axvline(f, color="0.6", linestyle=":", linewidth=1)
    if highpass_hz is not None:
        axis.axvspan(frequencies[0], highpass_hz, color="0.9", zorder=0,
                     label=f"below the {highpass_hz:g} Hz high-pass")
    axis.set(xlabel="frequency, Hz", ylabel="|recovered / true road|",
             title="road to recovered road, nominal car (dotted: frequency-penalty points)")
    axis.legend()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_figures(comparison: Comparison, out: Path) -> list[Path]:
    """The convergence, recovery and frequency-response figures in ``out``."""
    s = comparison.settings
    winner = comparison.best_run(comparison.winner)
    scorer = TestScorer(s)
    return [
        plot_convergence({n: [r.result for r in runs] for n, runs in comparison.runs.items()},
                         out / "convergence.png"),
        plot_recovery(scorer, comparison.winner, winner.result.gains, out / "recovery.png"),
        plot_frequency_response({n: comparison.best_run(n).result.gains
                                 for n in comparison.runs}, s.car, s.sensors, s.fs,
                                s.frequencies_hz, out / "frequency_response.png",
                                highpass_hz=scorer.highpass.cutoff_hz, method=s.method),
    ]

