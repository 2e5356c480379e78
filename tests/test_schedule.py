"""The ``schedule`` plug-in and :class:`road_env.SchedulePolicy`: cells, class estimate,
the policy file, the runtime."""

import numpy as np
import pytest
from optimizer_helpers import SMALL

from optimizers import registry
from optimizers.problem import build_problem
from road_env import THESIS_CAR, GainBounds, GainFile, SchedulePolicy
from road_env.features import FeatureSpec, window_features
from road_env.gainfile import read_gain_file, write_gain_file
from road_env.policy import policy_from_dict

SETTINGS = SMALL.with_(sensors="sprung", randomisation=SMALL.randomisation.__class__(
    road_classes=("A", "D"), speed_range=(10.0, 25.0)))


def small_policy(interpolation="linear") -> SchedulePolicy:
    bounds = GainBounds("sprung")
    table = np.array([[[-0.5, -0.5], [0.0, 0.0]], [[0.5, 0.5], [1.0, 1.0]]])
    return SchedulePolicy(FeatureSpec(), bounds, 1.0, class_weights=[1.0, 0, 0, 0],
                          class_bias=0.0, class_grid=[0.0, 3.0], speed_grid=[10.0, 30.0],
                          table=table, interpolation=interpolation)


def features(band: float, speed: float) -> np.ndarray:
    return np.array([band, 0.0, 0.0, speed / 30.0, 0.0, 0.0])


def test_schedule_interpolates_or_takes_the_nearest_cell_and_clamps():
    policy = small_policy()
    np.testing.assert_allclose(policy.unit_action(features(0.0, 10.0)), [-0.5, -0.5])
    np.testing.assert_allclose(policy.unit_action(features(3.0, 30.0)), [1.0, 1.0])
    np.testing.assert_allclose(policy.unit_action(features(1.5, 20.0)), [0.25, 0.25])
    np.testing.assert_allclose(policy.unit_action(features(9.0, 99.0)), [1.0, 1.0])  # clamp
    nearest = small_policy("nearest")
    np.testing.assert_allclose(nearest.unit_action(features(1.0, 22.0)), [0.0, 0.0])
    again = policy_from_dict(nearest.to_dict())
    assert isinstance(again, SchedulePolicy) and again.interpolation == "nearest"
    np.testing.assert_array_equal(again.table, nearest.table)
    with pytest.raises(ValueError, match="table"):
        SchedulePolicy(FeatureSpec(), GainBounds("sprung"), 1.0, [1.0, 0, 0, 0], 0.0,
                       [0.0, 3.0], [10.0, 30.0], np.zeros((2, 3, 2)))
    with pytest.raises(ValueError, match=r"policy\.interpolation"):
        policy_from_dict(nearest.to_dict() | {"interpolation": "cubic"})


def test_the_runtime_loads_a_schedule_from_a_gain_file(tmp_path):
    gain_file = GainFile.create(THESIS_CAR, "sprung", 300.0, [1000.0], 100.0,
                                policy=small_policy("nearest"))
    write_gain_file(tmp_path / "g.json", gain_file)
    assert isinstance(read_gain_file(tmp_path / "g.json").policy, SchedulePolicy)


@pytest.fixture(scope="module")
def result():
    return registry.create("schedule", n_speeds=2, cell_drives=2, cell_s=4.0,
                           cell_budget=8).optimize(build_problem(SETTINGS), 20, seed=0)


def test_schedule_tunes_every_cell_and_estimates_the_class_from_accelerations(result):
    policy = result.policy
    assert isinstance(policy, SchedulePolicy) and result.evaluations == 20
    assert policy.table.shape == (2, 2, 2) and policy.speed_grid.tolist() == [10.0, 25.0]
    assert 0 < result.info["cell_evaluations"] <= 4 * 8
    # Class D windows read rougher than class A ones (class index 3 against 0).
    rng = np.random.default_rng(0)
    for road_class, expected in (("A", 0.0), ("D", 3.0)):
        cell = registry.get("schedule")().cell_settings(SETTINGS, 99, road_class, 20.0)
        measured = cell.training_roads().measured[0]
        estimates = [policy.road_class(window_features(
            policy.features, measured[:, s:s + 200], 200.0, 20.0, np.zeros(2)))
            for s in rng.integers(0, measured.shape[-1] - 200, 5)]
        assert abs(np.median(estimates) - expected) < 1.0
