"""The oracle row of the changing-drive table: hindsight-best grid gains per window."""

import numpy as np
import pytest
from optimizer_helpers import SMALL

from optimizers.adaptive import AdaptiveTest

BASE = np.array([50.0, 14.0])


@pytest.fixture(scope="module")
def adaptive():
    return AdaptiveTest(SMALL.with_(sensors="sprung"), 2, 6.0)


def test_grid_is_a_log_grid_about_the_base_gains_clipped_into_the_box(adaptive):
    grid = adaptive.oracle_grid(BASE, per_axis=3, decades=1.0)
    assert grid.shape == (9, 2)
    assert any(np.allclose(g, BASE) for g in grid)
    np.testing.assert_allclose(np.unique(grid[:, 0]), [5.0, 50.0, 500.0])
    near_bound = adaptive.oracle_grid(np.array([1e4, 14.0]), per_axis=3, decades=1.0)
    assert near_bound[:, 0].max() == 1e4 and len(near_bound) == 6  # clipped, deduplicated
    with pytest.raises(ValueError, match="per_axis must be odd"):
        adaptive.oracle_grid(BASE, per_axis=4)
    with pytest.raises(ValueError, match="base must have 2 gains"):
        adaptive.oracle_grid(np.array([1.0, 2.0, 3.0]))


def test_oracle_takes_the_best_grid_gains_of_every_window(adaptive):
    grid = adaptive.oracle_grid(BASE, per_axis=3, decades=1.0)
    oracle = adaptive.score_oracle(BASE, per_axis=3, decades=1.0)
    per_window = np.array([[w for s in adaptive.seeds
                            for w in adaptive.env.evaluate_constant(g, s).penalties]
                           for g in grid])
    best = per_window.min(axis=0)
    assert oracle.penalty == pytest.approx(best.mean(), rel=1e-12)
    assert oracle.adaptive and oracle.unstable == 0
    # Never worse than the base gains held, and here strictly better (the windows differ).
    assert oracle.penalty < adaptive.score_constant(BASE).penalty


def test_the_policies_gain_sets_join_the_grid_once(adaptive):
    """A schedule's cells (or a selection policy's choices) join the oracle's candidates,
    so it bounds a policy choosing among them; near-equal sets count once."""
    from optimizers.adaptive import policy_gain_sets
    from road_env.policy import SchedulePolicy

    grid = adaptive.oracle_grid(BASE, per_axis=3, decades=1.0)
    bounds = adaptive.env.bounds
    cells = np.array([[700.0, 3000.0], [0.3, 0.2]])
    table = bounds.to_unit(np.vstack([cells, cells * (1 + 1e-4)])).reshape(2, 2, 2)
    schedule = SchedulePolicy(features=adaptive.env.feature_spec, bounds=bounds, window_s=1.0,
                              class_weights=np.zeros(4), class_bias=1.0,
                              class_grid=np.array([0.0, 1.0]),
                              speed_grid=np.array([10.0, 20.0]), table=table)
    extra = policy_gain_sets(schedule)
    np.testing.assert_allclose(extra[:2], cells, rtol=1e-9)
    assert policy_gain_sets(object()).size == 0
    joined = adaptive.oracle_grid(BASE, per_axis=3, decades=1.0, extra=extra)
    assert len(joined) == len(grid) + 2  # the near-copies merged with their cells
    for cell in cells:
        assert any(np.allclose(g, cell, rtol=1e-9) for g in joined)
    with_cells = adaptive.score_oracle(BASE, per_axis=3, decades=1.0, extra=extra)
    assert with_cells.penalty <= adaptive.score_oracle(BASE, per_axis=3, decades=1.0).penalty
