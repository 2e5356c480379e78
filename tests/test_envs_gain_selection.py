"""GainSelection-v0: API conformance, seeding, pickling, batching, bad input."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from envs_helpers import GAIN_SELECTION_ID, SMALL_GAIN_SELECTION
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import road_env
from road_env.envs import GainSelectionEnv

GAINS = np.array([[1.0, 3.0, 30.0], [0.5, 10.0, 100.0], [4.0, 1.0, 5.0], [0.2, 0.1, 300.0]])


def make(**changes) -> GainSelectionEnv:
    return GainSelectionEnv(**(SMALL_GAIN_SELECTION | changes))


@pytest.mark.parametrize("penalty", ["time", "frequency"])
def test_gymnasium_and_sb3_checkers_pass_without_warnings(penalty):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # Through make, so the checker finds a spec to test the render modes with.
        env = gym.make(GAIN_SELECTION_ID, penalty=penalty, render_mode="rgb_array",
                       **SMALL_GAIN_SELECTION)
        gym_check_env(env.unwrapped, skip_render_check=False)
        sb3_check_env(make(penalty=penalty), warn=True)
    assert [str(w.message) for w in caught] == []


def test_make_passes_kwargs_and_the_passive_checker_is_silent():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(GAIN_SELECTION_ID, sensors="sprung", vehicle="golden",
                       **SMALL_GAIN_SELECTION)
        obs, _ = env.reset(seed=1)
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert [str(w.message) for w in caught] == []
    assert env.unwrapped.car == road_env.GOLDEN_CAR
    assert env.action_space.shape == (2,) and obs.shape == (4,)  # 3 bands + speed
    assert terminated and truncated  # one-step episode; TimeLimit(1) also flags truncation
    assert reward == -info["penalty"]


def test_same_seed_same_episode_other_seed_other_roads():
    a, b = make(), make()
    obs_a, info_a = a.reset(seed=5)
    obs_b, info_b = b.reset(seed=5)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(info_a["speeds"], info_b["speeds"])
    action = np.array([0.1, -0.3, 0.4], dtype=np.float32)
    step_a, step_b = a.step(action), b.step(action)
    assert step_a[1] == step_b[1]
    np.testing.assert_array_equal(step_a[4]["per_road"], step_b[4]["per_road"])
    obs_c, _ = b.reset(seed=6)
    assert not np.array_equal(obs_a, obs_c)


def test_unseeded_resets_follow_the_first_seed():
    a, b = make(), make()
    a.reset(seed=9)
    b.reset(seed=9)
    np.testing.assert_array_equal(a.reset()[0], b.reset()[0])


def test_pickled_env_steps_the_same():
    env = make(render_mode="rgb_array")
    env.reset(seed=2)
    clone = pickle.loads(pickle.dumps(env))
    action = np.array([0.0, 0.2, 0.5], dtype=np.float32)
    assert env.step(action)[1] == clone.step(action)[1]
    np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])  # same generator state


def test_observation_is_the_mean_window_features_of_the_drives():
    env = make()
    obs, _ = env.reset(seed=4)
    road_set = env.scenario().road_set
    spec = env.feature_spec
    expected = np.mean([road_env.features.window_features(spec, m, env.fs, v, np.empty(0))
                        for m, v in zip(road_set.measured, road_set.speeds, strict=True)],
                       axis=0)
    np.testing.assert_allclose(obs, expected, rtol=1e-6)
    assert obs[-1] == pytest.approx(np.mean(road_set.speeds) / 30.0, rel=1e-6)
    assert len(env.observation_names) == obs.size
    assert env.observation_space.contains(obs)


def test_reward_is_the_core_penalty_and_info_carries_its_parts():
    env = make()
    env.reset(seed=3)
    action = env.gains_to_action(GAINS[0])
    _, reward, _, _, info = env.step(action)
    gains = env.action_to_gains(action)
    result = env.scenario().time_penalty.evaluate(gains[0], gains[1:])
    assert reward == -result.penalty
    np.testing.assert_array_equal(info["per_road"], result.per_road)
    np.testing.assert_allclose(info["gains"], GAINS[0], rtol=1e-6)  # float32 action
    assert info["relative_rms"] == result.relative_rms
    assert info["stability_margin"] == result.stability_margin
    assert info["unstable"] is False and info["action_clipped"] is False


def test_action_and_gains_convert_both_ways_on_a_log_scale():
    env = make()
    np.testing.assert_allclose(env.action_to_gains([-1, -1, 1]), [0.01, 0.01, 1e5])
    np.testing.assert_allclose(env.action_to_gains([0, 0, 0]),
                               [10.0, np.sqrt(1e3), np.sqrt(1e3)])
    np.testing.assert_allclose(env.action_to_gains(env.gains_to_action(GAINS)), GAINS,
                               rtol=1e-5)
    assert env.gains_to_action(GAINS[0]).dtype == np.float32


def test_out_of_range_actions_clip_and_say_so():
    env = make()
    env.reset(seed=0)
    _, clipped_reward, _, _, info = env.step(np.array([3.0, -7.0, 1.5]))
    assert info["action_clipped"] is True
    np.testing.assert_allclose(info["gains"], [1e4, 0.01, 1e5])
    env.reset(seed=0)
    _, edge_reward, _, _, info = env.step(np.array([1.0, -1.0, 1.0]))
    assert clipped_reward == edge_reward and info["action_clipped"] is False


@pytest.mark.parametrize("action, message", [
    ([np.nan, 0.0, 0.0], "finite"),
    ([0.0, np.inf, 0.0], "finite"),
    ([0.0, 0.0], r"shape \(3,\)"),
    ([[0.0, 0.0, 0.0]], r"shape \(3,\)"),
    ("abc", "3 numbers"),
    (None, r"shape \(3,\)"),
])
def test_bad_actions_are_clear_value_errors(action, message):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_unstable_gains_score_the_finite_unstable_penalty():
    env = make(g_range=(0.05, 20.0), h_range=(1e-3, 1e7))
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.0, -1.0, 1.0]))  # G=1, H=[1e-3, 1e7]
    assert info["unstable"] is True and info["stability_margin"] < 0
    assert reward == -road_env.UNSTABLE_PENALTY
    image = GainSelectionEnv(**(SMALL_GAIN_SELECTION | dict(
        g_range=(0.05, 20.0), h_range=(1e-3, 1e7), render_mode="rgb_array")))
    image.reset(seed=0)
    image.step(np.array([0.0, -1.0, 1.0]))
    assert image.render().shape[2] == 3


def test_score_population_equals_stepping_one_candidate_at_a_time():
    env = make()
    env.reset(seed=8)
    batch = env.score_population(GAINS)
    one_by_one = []
    for row in GAINS:
        env.reset(seed=8)
        one_by_one.append(-env.step(env.gains_to_action(row))[1])
    # Steps go through float32 actions: the gains differ by ~1e-7 relative.
    np.testing.assert_allclose(batch, one_by_one, rtol=1e-4)
    exact = [env.scenario().evaluate(row)["penalty"] for row in GAINS]
    np.testing.assert_array_equal(batch, exact)
    assert len(set(batch.round(12))) == len(GAINS)  # the candidates really differ


def test_frequency_penalty_is_the_mean_over_the_true_cars():
    env = make(penalty="frequency", frequencies_hz=(1.0, 5.0))
    env.reset(seed=1)
    row = GAINS[1]
    scenario = env.scenario()
    expected = np.mean([road_env.FrequencyDomainPenalty(env.car, "both", (1.0, 5.0),
                                                        plant_car=car)(row[0], row[1:])
                        for car in scenario.road_set.cars])
    assert env.score_population(row[None])[0] == pytest.approx(expected, rel=1e-12)
    _, reward, _, _, info = env.step(env.gains_to_action(row))
    assert reward == pytest.approx(-expected, rel=1e-4)
    assert info["time_penalty"] != info["penalty"]  # the time-domain one is still reported


def test_scenario_of_a_seed_is_the_one_reset_draws_and_changes_nothing():
    env = make()
    env.reset(seed=1)
    current = env.scenario().road_set.road.copy()
    ahead = env.scenario(seed=2)
    np.testing.assert_array_equal(env.scenario().road_set.road, current)
    env.reset(seed=2)
    np.testing.assert_array_equal(env.scenario().road_set.road, ahead.road_set.road)
    np.testing.assert_array_equal(ahead.score_population(GAINS), env.score_population(GAINS))
    restored = pickle.loads(pickle.dumps(ahead))  # optimisers ship it to workers
    np.testing.assert_array_equal(restored.score_population(GAINS), env.score_population(GAINS))


@pytest.mark.parametrize("gains, message", [
    (np.ones(3), r"shape \(n_candidates, 3\)"),
    (np.ones((2, 2)), r"shape \(n_candidates, 3\)"),
    ([[np.nan, 1.0, 1.0]], "finite"),
    ([[0.0, 1.0, 1.0]], "G must be positive"),
])
def test_score_population_rejects_bad_gains(gains, message):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.score_population(gains)


def test_render_is_an_rgb_uint8_image_before_and_after_a_step():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    env.step(np.zeros(3, dtype=np.float32))
    after = env.render()
    for image in (before, after):
        assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8
        assert image.shape[0] > 100 and image.shape[1] > 100
    assert not np.array_equal(before, after)  # the recovered road is drawn
    assert GainSelectionEnv.metadata["render_modes"] == ["rgb_array"]


@pytest.mark.parametrize("kwargs, message", [
    (dict(vehicle="truck"), "unknown vehicle preset 'truck'"),
    (dict(vehicle={"ms": 1.0}), "vehicle parameters must be exactly"),
    (dict(vehicle={"ms": -1.0, "mu": 1, "ks": 1, "cs": 1, "kt": 1}), "QuarterCar.ms"),
    (dict(sensors="wheel"), "sensors must be one of"),
    (dict(road_classes=("A", "Z")), "ISO 8608 classes"),
    (dict(speed_range=(10.0, 5.0)), "speed_range"),
    (dict(speed_range=5.0), "speed_range must be a"),
    (dict(duration=-1.0), "duration must be finite and > 0"),
    (dict(duration=1.0), "leaves no samples to score"),
    (dict(fs=0), "fs must be finite"),
    (dict(n_roads=0), "n_roads must be a positive integer"),
    (dict(n_roads=2.5), "n_roads must be a positive integer"),
    (dict(noise_std=-0.1), "noise_std"),
    (dict(parameter_spread=1.5), "parameter_spread"),
    (dict(penalty="l1"), "penalty must be one of"),
    (dict(penalty="frequency", frequencies_hz=(-1.0,)), "frequencies_hz"),
    (dict(highpass_cutoff_hz=150.0), "below the Nyquist frequency"),
    (dict(highpass_order=0), "highpass_order"),
    (dict(g_range=(1.0, 0.1)), "g_range"),
    (dict(feature_spec={"bands": 1}), "unknown fields"),
    (dict(plant="rigid"), "unknown plant"),
    (dict(render_mode="human"), "render_mode must be one of"),
])
def test_bad_arguments_are_clear_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make(**kwargs)


def test_settings_reach_the_scenario():
    env = make(vehicle={"ms": 400.0, "mu": 40.0, "ks": 20e3, "cs": 1e3, "kt": 2e5},
               road_classes="C", speed_range=(12.0, 12.0), parameter_spread=0.0,
               noise_std=0.0, n_roads=3, duration=5.0, sensors="unsprung")
    env.reset(seed=0)
    road_set = env.scenario().road_set
    assert road_set.classes == ("C", "C", "C") and np.all(road_set.speeds == 12.0)
    assert all(car == env.car for car in road_set.cars)
    assert road_set.measured.shape[:2] == (3, 1)
    # No noise, no spread: the measurements are the nominal car's exactly.
    np.testing.assert_allclose(road_set.measured,
                               road_env.measure(env.car, "unsprung", road_set.road, env.fs),
                               atol=1e-12)


@pytest.mark.parametrize("plant", ["nonlinear", "half-car"])
def test_other_plants_make_the_data_and_change_the_score(plant):
    linear, other = make(), make(plant=plant)
    linear.reset(seed=2)
    other.reset(seed=2)
    action = linear.unwrapped.gains_to_action([1.0, 3.0, 30.0])
    _, reward_linear, *_ = linear.step(action)
    _, reward_other, _, _, info = other.step(action)
    assert np.isfinite(reward_other) and not info["unstable"]
    assert reward_other != reward_linear
