"""The default gain box holds the optimum of the default problems (issue 11).

For each default problem (body sensor, both accelerometers, the nonlinear car) the training
penalty is searched without bounds, in log gains over a region wider than the box (a grid,
then Nelder-Mead from its best points), and within the box (a grid of the unit box, then a
bounded Nelder-Mead). The box's best must be as good as the unbounded optimum, and no bound
may bind there (:func:`optimizers.binding.binding_bounds`). The nonlinear car runs on 4
drives x 6 s at 250 Hz of the same randomisation: its simulation costs minutes for the
default 16 x 20 s at 500 Hz (whose optimum, G 464, H 1065, measured once, is inside too).
"""

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize

from optimizers.binding import binding_bounds, on_bounds
from optimizers.problem import ProblemSettings, TrainingObjective
from road_env import GainBounds

PROBLEMS = {
    "sprung": ProblemSettings(sensors="sprung"),
    "both": ProblemSettings(sensors="both"),
    "nonlinear": ProblemSettings(sensors="sprung", plant="nonlinear", n_roads=4,
                                 duration=6.0, fs=250.0),
}


def unbounded_optimum(objective, dimension: int) -> tuple[np.ndarray, float]:
    """Best log-gain point: a grid two decades wider than the box each way, then NM."""
    axes = [np.log(np.geomspace(1e-4, 1e6, 6))] + [np.log(np.geomspace(1e-4, 1e7, 6))] * (
        dimension - 1)
    grid = np.array(list(itertools.product(*axes)))
    values = objective(np.exp(grid))
    best = None
    for start in grid[np.argsort(values)[:2]]:
        result = minimize(lambda x: float(objective(np.exp(x)[None, :])[0]), start,
                          method="Nelder-Mead",
                          options={"maxfev": 200, "xatol": 1e-3, "fatol": 1e-9})
        if best is None or result.fun < best.fun:
            best = result
    return np.exp(best.x), float(best.fun)


def best_in_box(objective, bounds: GainBounds, optimum: np.ndarray) -> tuple[np.ndarray, float]:
    """Best point of the box: a bounded NM from the unbounded ``optimum`` clipped into the
    box and from the best two points of a grid of the unit box."""
    points = 17 if bounds.dimension == 2 else 9  # fine enough for the G-H ridge
    grid = np.array(list(itertools.product(np.linspace(-1, 1, points),
                                           repeat=bounds.dimension)))
    values = objective(bounds.to_physical(grid))
    best = None
    for start in [bounds.to_unit(optimum), *grid[np.argsort(values)[:2]]]:
        result = minimize(lambda u: float(objective(bounds.to_physical(u)[None, :])[0]),
                          start, method="Nelder-Mead", bounds=[(-1, 1)] * bounds.dimension,
                          options={"maxfev": 200, "xatol": 1e-4, "fatol": 1e-9,
                                   "initial_simplex": np.vstack([start, start + np.diag(
                                       np.where(start < 0.9, 0.1, -0.1))])})
        if best is None or result.fun < best.fun:
            best = result
    return bounds.to_physical(best.x), float(best.fun)


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_the_default_box_holds_the_optimum(name):
    settings = PROBLEMS[name]
    objective = TrainingObjective(settings)
    bounds = settings.bounds
    optimum, value = unbounded_optimum(objective, bounds.dimension)
    inside, value_inside = best_in_box(objective, bounds, optimum)
    assert value_inside <= value * (1 + 1e-3)
    assert binding_bounds(objective, bounds, inside) == []


def test_the_old_box_bound_the_body_sensor_gains():
    """The check can fail: in the old (0.05, 20) box the body-sensor optimum sits on G's
    upper bound, and a decade beyond it the penalty is lower."""
    settings = PROBLEMS["sprung"].with_(g_range=(0.05, 20.0), h_range=(0.01, 1000.0))
    objective = TrainingObjective(settings)
    bounds = settings.bounds
    best, _ = best_in_box(objective, bounds, unbounded_optimum(objective, 2)[0])
    assert on_bounds(bounds, best) == [(0, "high")]
    assert binding_bounds(objective, bounds, best) == ["G high"]


def test_a_bound_beyond_which_nothing_changes_does_not_bind():
    flat = GainBounds("sprung", (0.1, 10.0), (0.1, 10.0))

    def objective(gains):  # falls with G up to the bound, flat beyond it
        return 1.0 / np.minimum(gains[:, 0], 10.0) + np.log(gains[:, 1]) ** 2

    assert on_bounds(flat, [10.0, 1.0]) == [(0, "high")]
    assert binding_bounds(objective, flat, np.array([10.0, 1.0])) == []
    assert binding_bounds(lambda g: 1.0 / g[:, 0], flat, np.array([10.0, 1.0])) == ["G high"]


def test_a_policys_gain_sets_on_a_bound_are_reported():
    """compare's bounds column names a schedule's cells (or a selection policy's choices)
    on a bound, beside the static gains' marks."""
    from optimizers.base import Problem, Result
    from optimizers.compare import bound_marks, gain_set_marks
    from road_env.features import FeatureSpec
    from road_env.policy import SchedulePolicy

    bounds = GainBounds("sprung")
    problem = Problem(bounds, lambda gains: np.ones(len(gains)))
    cells = np.array([[[300.0, 1000.0], [1e4, 1e5]], [[100.0, 900.0], [2000.0, 5e4]]])
    policy = SchedulePolicy(features=FeatureSpec(), bounds=bounds, window_s=1.0,
                            class_weights=np.zeros(4), class_bias=1.0,
                            class_grid=np.array([0.0, 1.0]), speed_grid=np.array([10.0, 20.0]),
                            table=bounds.to_unit(cells.reshape(-1, 2)).reshape(2, 2, 2))
    result = Result("schedule", 0, np.array([300.0, 1000.0]), 0.1, 1, 1, 0.0, np.ones(1),
                    policy=policy)
    assert bound_marks(problem, result.gains) == ""  # the policy's own base gains
    assert gain_set_marks(problem, result.policy) == ("1 of 4 gain sets on a bound (G high, "
                                                      "H_sprung high)")
    inside = Result("schedule", 0, np.array([300.0, 1000.0]), 0.1, 1, 1, 0.0, np.ones(1),
                    policy=SchedulePolicy(**{**policy.__dict__,
                                             "table": bounds.to_unit(np.full((4, 2), 500.0))
                                             .reshape(2, 2, 2)}))
    assert gain_set_marks(problem, inside.policy) == ""
