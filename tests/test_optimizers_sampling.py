"""Space-filling starts: the samples cover the box, and on the rough body-sensor penalty the
multi-start local searches beat random search in every seed, within the one budget."""

import numpy as np
import pytest
from optimizer_helpers import SMALL, log_sphere

from optimizers import Problem, registry
from optimizers.problem import build_problem
from optimizers.sampling import SAMPLERS, next_start, space_filling
from road_env import GainBounds

SEEDS = range(6)
BUDGET = 60


@pytest.fixture(scope="module")
def rough_problem():
    """The body sensor alone: aliasing bands make its penalty rough (3 short drives)."""
    return build_problem(SMALL.with_(sensors="sprung"))


@pytest.fixture(scope="module")
def random_penalties(rough_problem):
    return np.array([registry.create("random").optimize(rough_problem, BUDGET, s).penalty
                     for s in SEEDS])


@pytest.mark.parametrize("name", ["nelder-mead", "cmaes"])
def test_sampled_starts_beat_random_search_in_every_seed(rough_problem, random_penalties,
                                                         name):
    penalties = np.array([registry.create(name).optimize(rough_problem, BUDGET, s).penalty
                          for s in SEEDS])
    # From random starts nelder-mead ended at 0.82 for one seed of these six (random's
    # median 0.061): the sample must keep every seed out of the poor basins.
    assert penalties.max() < np.median(random_penalties)
    assert penalties.mean() < random_penalties.mean()


def test_random_starts_alone_can_lose_to_random_search(rough_problem, random_penalties):
    """The comparison above can fail: without the sample, separation and coarse stops,
    nelder-mead is trapped in a poor basin for some seed (measured: 0.82 against 0.06)."""
    bare = registry.create("nelder-mead", sample_fraction=0.0, separation=0.0, rtol=0.0,
                           polish=0.0, xatol=1e-3)
    penalties = np.array([bare.optimize(rough_problem, BUDGET, s).penalty for s in SEEDS])
    assert penalties.max() > 2 * np.median(random_penalties)


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("budget", [1, 3, 10, 37])
@pytest.mark.parametrize("name, options", [
    ("nelder-mead", {"sample_fraction": 0.5, "polish": 0.3}),
    ("nelder-mead", {"sample_fraction": 0.9, "polish": 0.9}),
    ("cmaes", {"sample_fraction": 0.5, "polish": 0.3}),
    ("cmaes", {"sample_fraction": 0.9, "polish": 0.5})])
def test_sample_and_polish_stay_within_the_budget(name, options, sampler, budget):
    problem = Problem(GainBounds("both"), log_sphere)
    result = registry.create(name, sampler=sampler, **options).optimize(problem, budget, 0)
    assert result.evaluations == budget == problem.penalties.size


def test_sample_is_the_first_evaluations_and_the_first_start_is_its_best():
    problem = Problem(GainBounds("both"), log_sphere)
    result = registry.create("nelder-mead", sample_fraction=0.25, polish=0.0).optimize(
        problem, 40, seed=2)
    sample = space_filling(10, 3, np.random.default_rng(2), "sobol")
    np.testing.assert_array_equal(problem.points[:10], sample)
    best = sample[np.argmin(problem.penalties[:10])]
    np.testing.assert_array_equal(problem.points[10], best)  # the simplex's first vertex
    assert result.info["starts"] >= 1


def test_cmaes_runs_start_from_the_samples_best_distinct_points():
    # Each exploring run takes at most a third of the exploring budget, so several of the
    # sample's basins are run; every start is a sample point (the generation's candidates
    # once overwrote the sample's, and later runs started elsewhere), away from the earlier
    # runs' starts and best points; the last run polishes the best point found.
    problem = Problem(GainBounds("both"), log_sphere)
    cmaes = registry.create("cmaes")
    result = cmaes.optimize(problem, 120, seed=4)
    n_sample = 36  # 30 % of 120
    sample = problem.points[:n_sample]
    starts = np.array(result.info["starts"])
    exploring = starts[:-1]
    assert len(exploring) >= 3
    for start in exploring:
        assert np.min(np.abs(sample - start).max(axis=1)) == 0.0
    order = np.argsort(problem.penalties[:n_sample], kind="stable")
    np.testing.assert_array_equal(exploring[0], sample[order[0]])
    assert len({tuple(s) for s in exploring.tolist()}) == len(exploring)


@pytest.mark.parametrize("sampler", ["lhs", "sobol"])
def test_samples_fill_every_stratum_of_every_gain(sampler):
    """8 points: each gain's range cut in 8 equal strata has one point in each (Latin
    hypercube by construction; the first 8 scrambled Sobol points too)."""
    x = space_filling(8, 3, np.random.default_rng(5), sampler)
    assert x.shape == (8, 3) and np.all(np.abs(x) <= 1.0)
    strata = np.floor((x + 1.0) / 2.0 * 8).astype(int)
    for column in strata.T:
        assert sorted(column) == list(range(8))


def test_random_sample_is_uniform_points_of_the_generator():
    np.testing.assert_array_equal(space_filling(5, 2, np.random.default_rng(3), "random"),
                                  np.random.default_rng(3).uniform(-1.0, 1.0, (5, 2)))


def test_next_start_skips_points_near_visited_basins():
    candidates = [np.array([0.0, 0.0]), np.array([0.3, 0.0]), np.array([-0.6, 0.5])]
    visited = [np.array([0.1, 0.0])]
    np.testing.assert_array_equal(next_start(candidates, visited, 0.5), [-0.6, 0.5])
    assert candidates == [] and next_start(candidates, visited, 0.5) is None


@pytest.mark.parametrize("name, options, match", [
    ("nelder-mead", {"sampler": "halton"}, "sampler"),
    ("nelder-mead", {"sample_fraction": 1.0}, "sample_fraction"),
    ("nelder-mead", {"polish": -0.1}, "polish"),
    ("nelder-mead", {"separation": -1.0}, "separation"),
    ("nelder-mead", {"rtol": -1.0}, "rtol"),
    ("cmaes", {"sampler": "grid"}, "sampler"),
    ("cmaes", {"sample_fraction": -0.2}, "sample_fraction"),
    ("cmaes", {"separation": -0.5}, "separation"),
    ("cmaes", {"run_share": 0.0}, "run_share")])
def test_bad_sampling_options_are_refused(name, options, match):
    with pytest.raises(ValueError, match=f"{name}: {match}"):
        registry.create(name, **options)
