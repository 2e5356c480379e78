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
