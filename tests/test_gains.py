import numpy as np
import pytest

from road_env import GainBounds


def test_round_trip_and_log_scale():
    bounds = GainBounds("both", g_range=(0.1, 10.0), h_range=(0.01, 100.0))
    assert bounds.dimension == 3 and bounds.names == ("G", "H_sprung", "H_unsprung")
    np.testing.assert_allclose(bounds.to_physical([-1, -1, -1]), [0.1, 0.01, 0.01])
    np.testing.assert_allclose(bounds.to_physical([1, 1, 1]), [10.0, 100.0, 100.0])
    np.testing.assert_allclose(bounds.to_physical([0, 0, 0]), [1.0, 1.0, 1.0])  # geometric mid
    rng = np.random.default_rng(0)
    unit = rng.uniform(-1, 1, (50, 3))
    np.testing.assert_allclose(bounds.to_unit(bounds.to_physical(unit)), unit, atol=1e-12)


def test_clipping_and_errors():
    bounds = GainBounds("sprung")
    np.testing.assert_allclose(bounds.to_physical([5.0, -7.0]), [1e4, 0.01])
    np.testing.assert_allclose(bounds.to_unit([1e6, 1e-9]), [1.0, -1.0])
    assert bounds.contains([1.0, 1.0]) and not bounds.contains([1e5, 1.0])
    # The corners map exactly onto the bounds (no rounding a hair outside).
    assert bounds.contains(bounds.to_physical([1.0, 1.0]))
    assert bounds.contains(bounds.to_physical([-1.0, -1.0]))
    with pytest.raises(ValueError, match="2 entries"):
        bounds.to_physical([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        bounds.to_physical([np.nan, 0.0])
    with pytest.raises(ValueError, match="positive"):
        bounds.to_unit([0.0, 1.0])
    with pytest.raises(ValueError, match="g_range"):
        GainBounds("sprung", g_range=(1.0, 0.5))
