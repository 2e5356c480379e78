# These tests are about numpy's legacy global generator, which cma uses.
# ruff: noqa: NPY002
"""The built-in optimisers: better than random, reproducible, exactly on budget, and
leaving numpy's global generator alone."""

import numpy as np
import pytest
from optimizer_helpers import SMALL, log_sphere

from optimizers import Problem, registry
from optimizers.cmaes import CMAES, GlobalRandomState, cma_seed
from optimizers.problem import build_problem
from road_env import GainBounds

# rl trains a policy on the problem's settings, in environment steps: tests/test_optimizers_rl.py.
SEARCHERS = [name for name in registry.names() if not registry.get(name).trains_policy]
STATIC = [name for name in SEARCHERS if name != "random"]
BUDGET = 60


@pytest.fixture(scope="module")
def problem():
    return build_problem(SMALL)


@pytest.fixture(scope="module")
def random_median(problem):
    """Median over seeds of random search's best training penalty at :data:`BUDGET`."""
    return float(np.median([registry.create("random").optimize(problem, BUDGET, s).penalty
                            for s in range(5)]))


@pytest.mark.parametrize("name", STATIC)
def test_beats_random_search_median(problem, random_median, name):
    result = registry.create(name).optimize(problem, BUDGET, seed=0)
    assert result.penalty < random_median


@pytest.mark.parametrize("name", SEARCHERS)
def test_finds_a_known_optimum(name):
    """On a smooth bowl with its minimum inside the box, every method gets close to it."""
    problem = Problem(GainBounds("both", (0.05, 20.0), (0.01, 1000.0)), log_sphere)
    result = registry.create(name).optimize(problem, 400, seed=3)
    # The box spans 6 (G) and 11.5 (H) nepers: 400 random points land about one neper from
    # the optimum, a typical point five; the others must get within 5 % of the optimum.
    tolerance = 1.5 if name == "random" else 0.05
    assert result.penalty < tolerance**2
    assert result.penalty == pytest.approx(float(log_sphere(result.gains[None, :])[0]))


@pytest.mark.parametrize("name", SEARCHERS)
def test_same_seed_same_result_other_seed_other_result(problem, name):
    first = registry.create(name).optimize(problem, 40, seed=11)
    again = registry.create(name).optimize(problem, 40, seed=11)
    other = registry.create(name).optimize(problem, 40, seed=12)
    np.testing.assert_array_equal(first.gains, again.gains)
    np.testing.assert_array_equal(first.history, again.history)
    assert not np.array_equal(first.history, other.history)


@pytest.mark.parametrize("name", SEARCHERS)
@pytest.mark.parametrize("budget", [1, 7, 23, 61])
def test_budget_is_used_exactly(name, budget):
    """Budgets below, between and above population sizes: never more, never fewer."""
    problem = Problem(GainBounds("both"), log_sphere)
    result = registry.create(name).optimize(problem, budget, seed=0)
    assert result.evaluations == budget == result.history.size == problem.penalties.size


@pytest.mark.parametrize("name", SEARCHERS)
def test_global_numpy_random_state_is_untouched(name):
    np.random.seed(1234)
    before = np.random.get_state()
    registry.create(name).optimize(Problem(GainBounds("both"), log_sphere), 50, seed=0)
    after = np.random.get_state()
    np.testing.assert_array_equal(before[1], after[1])
    assert before[0] == after[0] and before[2:] == after[2:]


def test_cmaes_result_does_not_depend_on_the_global_state():
    """cma draws from np.random; its private stream is independent of the caller's."""
    results = []
    for outer in (0, 99):
        np.random.seed(outer)
        problem = Problem(GainBounds("both"), log_sphere)
        results.append(CMAES().optimize(problem, 50, seed=5).history)
    np.testing.assert_array_equal(*results)


def test_cma_seeds_are_never_zero_and_differ():
    seeds = {cma_seed(s, r) for s in range(50) for r in range(3)}
    assert 0 not in seeds and len(seeds) == 150
    assert all(0 < s < 2**31 for s in seeds)


def test_global_random_state_swaps_in_and_out():
    np.random.seed(0)
    outside = np.random.rand()
    np.random.seed(0)
    private = GlobalRandomState(seed=7)
    with private:
        a = np.random.rand()
    with private:
        b = np.random.rand()
    # Private stream continues where it was; the caller's stream is where it was.
    reference = np.random.RandomState(7)
    assert (a, b) == (reference.rand(), reference.rand())
    assert np.random.rand() == outside


@pytest.mark.parametrize("kwargs, match", [
    ({"pop_size": 1}, "pop_size"), ({"selection": "roulette"}, "selection"),
    ({"sbx_prob": 2.0}, "sbx_prob"), ({"sampling": "sobol"}, "sampling")])
def test_ga_options_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        registry.create("ga", **kwargs)


def test_ga_options_change_the_search(problem):
    default = registry.create("ga").optimize(problem, 40, seed=0)
    small = registry.create("ga", pop_size=8, selection="random").optimize(problem, 40, seed=0)
    assert small.info["generations"] == 5 and default.info["generations"] == 2
    assert not np.array_equal(default.history, small.history)


def test_ga_starts_from_a_latin_hypercube(problem):
    """The first generation fills every stratum of each gain (pymoo's LHS), where the
    random initial population leaves some empty."""
    from optimizers.base import Problem

    firsts = {}
    for sampling in ("lhs", "random"):
        seen: list[np.ndarray] = []

        def record(gains, seen=seen):
            seen.append(gains)
            return np.ones(len(gains))

        recorder = Problem(problem.bounds, record)
        registry.create("ga", pop_size=20, sampling=sampling).optimize(recorder, 20, seed=0)
        unit = problem.bounds.to_unit(np.vstack(seen))
        firsts[sampling] = [len(np.unique(np.floor((u + 1) / 2 * 20).clip(0, 19)))
                            for u in unit.T]
    assert firsts["lhs"] == [20] * problem.dimension
    assert min(firsts["random"]) < 20


def test_ga_nelder_mead_shares_one_budget(problem):
    result = registry.create("ga+nelder-mead", ga_fraction=0.4).optimize(problem, 50, seed=0)
    assert result.info["ga_evaluations"] == 20 and result.evaluations == 50
    assert result.info["nelder_mead_starts"] >= 1


def test_nelder_mead_restarts_until_the_budget_is_spent():
    # A bowl converges in well under 300 evaluations: restarts must use the rest.
    result = registry.create("nelder-mead", xatol=1e-2, fatol=1e-4).optimize(
        Problem(GainBounds("both"), log_sphere), 300, seed=0)
    assert result.info["starts"] > 1 and result.evaluations == 300
