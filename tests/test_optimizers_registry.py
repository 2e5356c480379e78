"""The registry and the plug-in interface: Problem, Optimizer, Result."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from optimizer_helpers import TARGET, log_sphere

from optimizers import BudgetExhausted, Optimizer, Problem, Registry, registry
from road_env import GainBounds


class Centre(Optimizer):
    """Evaluates the centre of the unit box, then one batch of zeros more."""

    def search(self, problem, seed):
        problem.evaluate_unit(np.zeros((1, problem.dimension)))


def make_problem():
    return Problem(GainBounds("both"), log_sphere)


def test_builtins_are_registered_in_order():
    assert registry.names() == ("random", "ga", "nelder-mead", "ga+nelder-mead", "cmaes",
                                "schedule", "rl")
    for name in registry.names():
        cls = registry.get(name)
        assert issubclass(cls, Optimizer) and cls.name == name
        assert isinstance(registry.create(name), cls)
    assert "cmaes" in registry and len(registry) == 7
    assert [n for n in registry.names() if registry.get(n).trains_policy] == ["schedule", "rl"]


def test_unknown_name_lists_the_registered_ones():
    with pytest.raises(ValueError, match=r"unknown optimiser 'bfgs'.*random, ga"):
        registry.get("bfgs")


def test_a_user_registers_one_class_and_it_runs():
    try:
        @registry.register("centre")
        class MyCentre(Centre):
            pass

        assert registry.names()[-1] == "centre" and registry.get("centre") is MyCentre
        result = registry.create("centre").optimize(make_problem(), budget=5, seed=0)
        assert result.optimizer == "centre"
        np.testing.assert_allclose(result.gains, GainBounds("both").to_physical(np.zeros(3)))
        assert result.evaluations == 1 and result.budget == 5
    finally:
        registry.unregister("centre")
    assert "centre" not in registry


def test_duplicate_names_are_refused_builtins_included():
    own = Registry()
    own.register("mine")(Centre)
    with pytest.raises(ValueError, match="'mine' is already registered"):
        own.register("mine")(Centre)
    with pytest.raises(ValueError, match=r"'cmaes' is already registered to optimizers\.cmaes"):
        registry.register("cmaes")(Centre)


@pytest.mark.parametrize("name", ["", "Has Space", "UPPER", "-lead"])
def test_malformed_names_are_refused(name):
    with pytest.raises(ValueError, match="optimiser name"):
        Registry().register(name)


def test_only_optimizer_classes_register():
    with pytest.raises(ValueError, match="only Optimizer subclasses"):
        Registry().register("fn")(lambda problem, seed: None)


def test_problem_counts_enforces_budget_and_keeps_history():
    problem = make_problem()
    problem.start(budget=5)
    unit = np.array([[0.0, 0.0, 0.0], [0.5, -0.5, 0.9], [2.0, -3.0, 0.0]])  # last one clipped
    penalties = problem.evaluate_unit(unit)
    np.testing.assert_allclose(penalties, log_sphere(GainBounds("both").to_physical(unit)))
    assert problem.evaluations == 3 and problem.remaining == 2
    with pytest.raises(BudgetExhausted, match="3 evaluations asked with 2 of 5 left"):
        problem.evaluate_unit(unit)
    assert problem.evaluations == 3  # a refused batch costs nothing
    problem.evaluate(TARGET[None, :])  # physical gains: the optimum, penalty 0
    assert problem.best_penalty == pytest.approx(0.0, abs=1e-24)
    np.testing.assert_allclose(problem.best_gains, TARGET)
    np.testing.assert_array_equal(problem.history, np.minimum.accumulate(problem.penalties))
    assert problem.points.shape == (4, 3) and np.all(np.abs(problem.points) <= 1)


def test_problem_rejects_bad_populations():
    problem = make_problem()
    problem.start(budget=10)
    with pytest.raises(ValueError, match=r"shape \(P, 3\)"):
        problem.evaluate_unit(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        problem.evaluate_unit(np.array([[np.nan, 0.0, 0.0]]))
    broken = Problem(GainBounds("both"), lambda g: np.zeros(len(g) + 1))
    broken.start(budget=3)
    with pytest.raises(ValueError, match="must return 1 finite penalties"):
        broken.evaluate_unit(np.zeros((1, 3)))


def test_optimize_validates_budget_and_seed():
    with pytest.raises(ValueError, match="budget must be a positive integer"):
        Centre().optimize(make_problem(), budget=0, seed=0)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        Centre().optimize(make_problem(), budget=3, seed=-1)


def test_optimizer_running_out_of_budget_ends_cleanly():
    class Greedy(Optimizer):
        def search(self, problem, seed):
            while True:  # never stops by itself: the budget stops it
                problem.evaluate_unit(np.zeros((2, problem.dimension)))

    result = Greedy().optimize(make_problem(), budget=7, seed=0)
    assert result.evaluations == 6 and result.history.size == 6  # 4th pair refused


def test_result_history_and_evaluations_to_reach():
    class Steps(Optimizer):
        def search(self, problem, seed):
            for x in (0.9, 0.5, 0.7, 0.1):
                problem.evaluate_unit(np.full((1, problem.dimension), x))

    result = Steps().optimize(make_problem(), budget=10, seed=0)
    values = log_sphere(GainBounds("both").to_physical(
        np.array([[0.9] * 3, [0.5] * 3, [0.7] * 3, [0.1] * 3])))
    np.testing.assert_allclose(result.history, np.minimum.accumulate(values))
    assert result.evaluations_to_reach(values[1]) == 2
    assert result.evaluations_to_reach(values[3]) == 4
    assert result.evaluations_to_reach(-1.0) is None
    assert result.policy is None and not result.is_policy
    assert result.penalty == values.min()


@pytest.mark.parametrize("module", ["optimizers.nelder_mead", "optimizers.schedule",
                                    "optimizers.rl", "optimizers.ga_nelder_mead"])
def test_a_plug_in_module_imports_first_in_a_fresh_interpreter(module):
    """Importing one built-in module before anything else registers every built-in in
    their order (it once failed: a circular import of a half-made module)."""
    code = (f"import {module}; from optimizers import registry; "
            f"print(','.join(registry.names()))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == [",".join(registry.names())]
