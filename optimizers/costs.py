"""Measured cost of a comparison's stages, so that its progress bar's ETA holds.

Before a comparison runs, :func:`comparison_stages` times the few operations its stages
are made of, on the comparison's own problem: a batch of penalty evaluations, a test
scoring, one ``AdaptiveGain-v0`` drive (the unit of the RL plug-in's training and of the
changing-drive test), and the Kalman smoother on a slice of one test drive. These timings
cost a fraction of a second and give every stage an estimate in seconds:
:class:`road_env.progress.Plan` then corrects each kind by the time its first stages
really took (RL training, for one, costs a few times its environment steps).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from optimizers.adaptive import make_env
from optimizers.base import Problem
from optimizers.problem import ProblemSettings, TestScorer
from optimizers.registry import registry

__all__ = ["REPORT_STAGES", "UnitCosts", "comparison_stages", "measure_unit_costs",
           "run_kind"]

#: PPO's seconds per training timestep over the environment's seconds per window
#: (measured 2.0-4.4 on 2 shared cores; the Plan corrects it after the first seed).
PPO_OVERHEAD = 4.0
#: Report stages: (kind, seconds) measured for ``--quick`` on 2 shared cores (the first
#: figure imports matplotlib); corrected like every other kind once the first has run.
REPORT_STAGES: tuple[tuple[str, float], ...] = (
    ("tables", 0.1), ("figure", 3.0), ("figure", 1.7), ("figure", 3.5), ("figure", 3.0),
    ("page", 0.05))


@dataclass(frozen=True)
class UnitCosts:
    """Seconds of the operations a comparison is made of, measured on its problem."""

    evaluation: float
    test_score: float
    window: float
    kalman_sample: float
    test_samples: int

    @property
    def kalman_reference(self) -> float:
        """The Kalman smoother on every test drive."""
        return self.kalman_sample * self.test_samples


def _timed(call: Callable[[], object], repeat: int = 1) -> float:
    started = time.perf_counter()
    for _ in range(repeat):
        call()
    return (time.perf_counter() - started) / repeat


def measure_unit_costs(settings: ProblemSettings, problem: Problem,
                       scorer: TestScorer) -> UnitCosts:
    """Time one of each operation (after a first call that warms caches up)."""
    from road_env.kalman import estimate_road

    centre = settings.bounds.to_physical(np.zeros((4, settings.bounds.dimension)))
    problem.start(8)
    problem.evaluate(centre)  # warm-up
    evaluation = _timed(lambda: problem.evaluate(centre)) / len(centre)
    scorer.score(centre[0])
    test_score = _timed(lambda: scorer.score(centre[0]))
    env = make_env(settings)

    def drive() -> None:
        env.reset(seed=0)
        done = False
        while not done:
            *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            done = terminated or truncated

    windows = max(1, round(settings.duration))
    window = _timed(drive) / windows
    road_set = scorer.penalty.road_set
    samples = min(road_set.measured.shape[-1], round(2 * road_set.fs))
    kalman_sample = _timed(lambda: estimate_road(
        road_set.measured[0][..., :samples], road_set.fs, settings.car, road_set.sensors,
        road_set.classes[0], road_set.speeds[0], settings.randomisation.noise_std,
        smooth=True)) / samples
    return UnitCosts(evaluation, test_score, window, kalman_sample,
                     road_set.measured.shape[0] * road_set.measured.shape[-1])


def run_kind(name: str) -> str:
    """The kind of the stages that run optimiser ``name`` (one seed each)."""
    return f"run {name}"


def policy_setup_seconds(optimizer: object, costs: UnitCosts,
                         settings: ProblemSettings) -> float:
    """Seconds a policy plug-in spends beside its budget and its training steps: the cells
    of ``schedule`` (each a Nelder-Mead on its own drives), and for ``rl`` with a teacher
    the teacher's schedule, the windows it drives for the cloning and the validation
    drives of the cloned, refined and teacher policies. 0 for other plug-ins.

    (With runs side by side in processes no run's time corrects another's estimate until
    one ends, so these are estimated, not left to the correction.)
    """
    from optimizers.schedule import GainSchedule

    options = getattr(optimizer, "options", {})
    windows = max(1, round(options.get("episode_s") or settings.duration))
    seconds = 0.0
    if options.get("teacher") == "schedule":
        cells = GainSchedule(**options.get("teacher_options", {})).options
        seconds += (options["teacher_windows"] + 3 * options["validation_drives"] * windows) \
            * costs.window
    elif isinstance(optimizer, GainSchedule):
        cells = options
    else:
        return 0.0
    n_cells = len(settings.randomisation.road_classes) * cells["n_speeds"]
    data = cells["cell_drives"] * cells["cell_s"] / (settings.n_roads * settings.duration)
    return seconds + n_cells * cells["cell_budget"] * costs.evaluation * data


def comparison_stages(costs: UnitCosts, settings: ProblemSettings, names: Sequence[str],
                      budget: int, seeds: Sequence[int], options: dict[str, dict],
                      adaptive_test: tuple[int, float],
                      reference: bool = True) -> list[tuple[str, float]]:
    """``(kind, estimated seconds)`` of every stage of a comparison, in order."""
    stages = []
    windows = adaptive_test[0] * adaptive_test[1]  # 1 s windows of the changing drives
    for name in names:
        optimizer = registry.create(name, **options.get(name, {}))
        seconds = budget * costs.evaluation + costs.test_score
        steps = optimizer.training_steps()
        if steps:  # its training, and its typical gains on a few training drives
            seconds += steps * costs.window * PPO_OVERHEAD + 5 * round(settings.duration) \
                * costs.window
        seconds += policy_setup_seconds(optimizer, costs, settings)
        stages += [(run_kind(name), seconds)] * len(seeds)
        if optimizer.trains_policy:
            stages += [("adaptive policy", 2 * windows * costs.window)] * len(seeds)
        stages += [("adaptive constant", windows * costs.window)] * len(seeds)
    if any(not registry.get(name).trains_policy for name in names):
        # The oracle: every gain of its grid about the best static gains, held constant.
        grid = 5 ** 2 if settings.bounds.dimension <= 2 else 3 ** settings.bounds.dimension
        stages.append(("adaptive oracle", grid * windows * costs.window))
    if reference:
        stages.append(("kalman reference", costs.kalman_reference))
    return stages
