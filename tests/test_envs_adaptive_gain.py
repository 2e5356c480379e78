"""AdaptiveGain-v0: API conformance, streaming across gain changes, seeding, bad input."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
import scipy.signal
from envs_helpers import ADAPTIVE_GAIN_ID, SMALL_ADAPTIVE_GAIN
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import road_env
from road_env.envs import AdaptiveGainEnv
from road_env.lti import foh_discretise

ACTIONS = np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.5], [-0.6, 0.4, 0.1], [0.8, 0.8, -0.9]],
                   dtype=np.float32)


def make(**changes) -> AdaptiveGainEnv:
    return AdaptiveGainEnv(**(SMALL_ADAPTIVE_GAIN | changes))


@pytest.mark.parametrize("sensors", ["both", "sprung", "unsprung"])
def test_gymnasium_and_sb3_checkers_pass_without_warnings(sensors):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(ADAPTIVE_GAIN_ID, render_mode="rgb_array", sensors=sensors,
                       **SMALL_ADAPTIVE_GAIN)
        gym_check_env(env.unwrapped, skip_render_check=False)
        sb3_check_env(make(sensors=sensors), warn=True)
    assert [str(w.message) for w in caught] == []


def test_one_episode_is_one_drive_of_whole_windows():
    env = make()
    obs, info = env.reset(seed=0)
    assert env.n_windows == 12 and env.window == 100
    assert env.drive.n_samples == 13 * 100  # lead-in + 12 scored windows
    assert env.observation_space.contains(obs)
    for step in range(1, 13):
        obs, reward, terminated, truncated, info = env.step(ACTIONS[step % 4])
        assert env.observation_space.contains(obs)
        assert not terminated and truncated == (step == 12)
        assert info["time"] == pytest.approx(0.5 * step)
        assert reward == -info["penalty"] < 0
    with pytest.raises(RuntimeError, match="drive has ended"):
        env.step(ACTIONS[0])


def test_observation_is_window_features_of_measurements_speed_and_gains():
    env = make()
    env.reset(seed=3)
    action = np.array([0.2, -1.5, 0.4], dtype=np.float32)  # clipped: the clipped one is seen
    obs, *_ = env.step(action)
    span = slice(100, 200)
    expected = road_env.features.window_features(
        env.feature_spec, env.drive.measured[:, span], env.fs,
        float(np.mean(env.drive.speed[span])), np.clip(action, -1, 1))
    np.testing.assert_array_equal(obs, expected)
    assert obs.size == len(env.observation_names) == 6 + 1 + 3


def _reference_recovery(env: AdaptiveGainEnv, gains_per_window: list[np.ndarray],
                        restart: bool = False) -> np.ndarray:
    """The observer stepped sample by sample in physical coordinates (no shifted states).

    ``x[k+1] = Ad x[k] + Bd0 q[k] + Bd1 q[k+1]``, with the matrices and ``q = H r`` of the
    window that holds sample ``k``: the state is continuous across a gain change.
    """
    drive, n = env.drive, env.window
    recovered = np.zeros(len(gains_per_window) * n)
    x = None
    for w, gains in enumerate(gains_per_window):
        observer = road_env.RecoveryObserver(env.model, gains[0], gains[1:])
        a, _, c, _ = observer.matrices
        b = np.zeros(a.shape[0])
        b[-1] = 1.0
        disc = foh_discretise(a, b, 1.0 / env.fs)
        q = gains[1:] @ drive.measured[:, w * n:(w + 1) * n + 1]
        if x is None or restart:
            x = np.zeros(a.shape[0])
        for k in range(n):
            recovered[w * n + k] = (c @ x)[0]
            if k + 1 == q.size:  # the drive's last sample
                break
            x = disc.Ad @ x + disc.Bd0[:, 0] * q[k] + disc.Bd1[:, 0] * q[k + 1]
    return recovered


def test_observer_state_carries_across_gain_changes_exactly():
    env = make(duration=2.0)
    env.reset(seed=1)
    gains = [env.initial_gains]
    for action in ACTIONS:
        gains.append(env.step(action)[4]["gains"])
    reference = _reference_recovery(env, gains)
    sos = np.vstack([env.highpass.sos(env.fs)] * 2)  # the high-pass twice
    expected = scipy.signal.sosfilt(sos, reference)
    got = env.recovered_highpassed
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))
    # The check can fail: restarting the observer at every window is far off.
    restarted = scipy.signal.sosfilt(sos, _reference_recovery(env, gains, restart=True))
    assert np.max(np.abs(restarted - got)) > 1e-2 * np.max(np.abs(got))


def test_constant_gains_window_by_window_equal_one_pass_over_the_drive():
    action = np.array([0.1, 0.2, 0.3], dtype=np.float32)
    probe = make()
    gains = probe.action_to_gains(action)
    env = make(initial_gains=gains)
    env.reset(seed=2)
    penalties = [env.step(action)[4]["penalty"] for _ in range(env.n_windows)]
    drive = env.drive
    observer = road_env.RecoveryObserver(env.model, gains[0], gains[1:])
    sos = np.vstack([env.highpass.sos(env.fs)] * 2)  # the high-pass twice
    recovered_hp = scipy.signal.sosfilt(sos, observer.recover(drive.measured, env.fs))
    true_hp = scipy.signal.sosfilt(sos, drive.road)
    # Each window's error over its segment's true power (the segment's scored samples).
    n = np.arange(true_hp.size)
    segment = np.searchsorted(drive.segment_starts, n / env.fs, side="right") - 1
    assert len(set(segment[100:])) > 1  # the drive changes segment
    power = {i: np.mean(true_hp[(segment == i) & (n >= 100)] ** 2) for i in set(segment)}
    reference = np.array([power[i] for i in segment])
    windows = np.arange(1, env.n_windows + 1)
    expected = [np.sum((recovered_hp - true_hp)[w * 100:(w + 1) * 100] ** 2)
                / np.sum(reference[w * 100:(w + 1) * 100]) for w in windows]
    np.testing.assert_allclose(penalties, expected, rtol=1e-8)
    np.testing.assert_allclose(env.true_highpassed, true_hp, rtol=0, atol=1e-12)


def test_same_seed_same_trajectory():
    def trajectory(seed):
        env = make()
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(env.n_windows):
            obs, reward, *_ = env.step(env.action_space.sample())
            out += [obs, [reward]]
        return np.concatenate(out)

    np.testing.assert_array_equal(trajectory(4), trajectory(4))
    assert not np.array_equal(trajectory(4), trajectory(5))


def test_a_drive_reset_again_by_its_seed_is_the_drive_drawn_afresh():
    """Drives are kept per seed (the held-out test scores many gains on the same drives):
    a reset by a seed seen before gives the same drive, scores and generator state as a
    new environment's first reset by it, whatever came in between."""
    seen = make()
    first = seen.evaluate_constant(np.array([3.0, 1.0, 30.0]), 7)
    seen.reset(seed=8)
    seen.reset()  # no seed: a new drive from the generator, not cached
    again = seen.evaluate_constant(np.array([3.0, 1.0, 30.0]), 7)
    fresh = make()
    expected = fresh.evaluate_constant(np.array([3.0, 1.0, 30.0]), 7)
    for result in (first, again):
        np.testing.assert_array_equal(result.penalties, expected.penalties)
    np.testing.assert_array_equal(seen.true_highpassed, fresh.true_highpassed)
    # The generator is where the draw left it: the next unseeded drives agree too.
    seen.reset(seed=7)
    fresh.reset(seed=7)
    seen.reset()
    fresh.reset()
    np.testing.assert_array_equal(seen.drive.road, fresh.drive.road)


def test_pickled_env_mid_drive_steps_the_same():
    env = make(render_mode="rgb_array")
    env.reset(seed=6)
    env.step(ACTIONS[1])
    clone = pickle.loads(pickle.dumps(env))
    for action in ACTIONS:
        a, b = env.step(action), clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]


def test_unstable_gains_end_the_drive_at_the_cost_of_every_window_left():
    env = make(g_range=(0.05, 20.0), h_range=(1e-3, 1e7), initial_gains=[1.0, 1.0, 1.0])
    env.reset(seed=0)
    env.step(np.zeros(3, dtype=np.float32))
    obs, reward, terminated, truncated, info = env.step(np.array([0.0, -1.0, 1.0]))
    assert info["unstable"] is True and terminated and not truncated
    assert reward == -road_env.UNSTABLE_PENALTY * (env.n_windows - 1)
    assert env.observation_space.contains(obs)
    with pytest.raises(RuntimeError, match="drive has ended"):
        env.step(np.zeros(3, dtype=np.float32))


def test_constant_policy_and_adaptive_policy_drive_the_same_drive():
    env = make()
    constant = env.evaluate_constant([1.0, 3.0, 30.0], seed=7)
    road = env.drive.road.copy()
    adaptive = env.run_policy(lambda obs: np.where(obs[6] > 0.5, 0.5, -0.5) * np.ones(3), 7)
    np.testing.assert_array_equal(env.drive.road, road)
    assert constant.penalties.shape == adaptive.penalties.shape == (env.n_windows,)
    np.testing.assert_allclose(constant.gains, [[1.0, 3.0, 30.0]] * env.n_windows, rtol=1e-6)
    assert constant.total_reward == pytest.approx(-np.sum(constant.penalties))
    # By hand: the same numbers, the lead-in on the same gains (as the runtime starts from
    # a gain file's); from the environment's initial gains the first windows differ.
    action = env.gains_to_action([1.0, 3.0, 30.0])
    env.reset(seed=7, options={"initial_gains": env.action_to_gains(action)})
    by_hand = [env.step(action)[1] for _ in range(env.n_windows)]
    np.testing.assert_array_equal(by_hand, -constant.penalties)
    env.reset(seed=7)
    from_centre = [env.step(action)[1] for _ in range(env.n_windows)]
    assert from_centre[0] != by_hand[0]


@pytest.mark.parametrize("changes, gains", [
    ({}, [1.0, 3.0, 30.0]), ({}, [50.0, 300.0, 1e4]), ({"sensors": "sprung"}, [400.0, 1e4]),
    ({"method": "tyre-force"}, [500 / 150000, 50 / 150000, 0.003])])
def test_evaluate_constant_is_the_constant_step_loop_number_for_number(changes, gains):
    # evaluate_constant runs all but the last window in one simulation: the same numbers
    # as stepping the constant action, and the environment left as the loop leaves it.
    env = make(**changes)
    fast = env.evaluate_constant(gains, seed=3)
    action = env.gains_to_action(gains)
    loop = env.run_policy(lambda _obs: action, 3, env.action_to_gains(action))
    np.testing.assert_array_equal(fast.penalties, loop.penalties)
    np.testing.assert_array_equal(fast.relative_rms, loop.relative_rms)
    np.testing.assert_array_equal(fast.gains, loop.gains)
    assert fast.total_reward == loop.total_reward and fast.unstable is loop.unstable is False
    recovered = env.recovered_highpassed
    env.evaluate_constant(gains, seed=3)
    np.testing.assert_array_equal(env.recovered_highpassed, recovered)
    with pytest.raises(RuntimeError, match="drive has ended"):
        env.step(action)


def test_evaluate_constant_on_the_default_drive_agrees_with_the_step_loop_to_rounding():
    # 59 windows of 500 samples in one run may take the block recursion, which the
    # window-by-window loop does not: the same numbers to rounding, not to the last bit.
    env = AdaptiveGainEnv(sensors="sprung")
    gains = env.action_to_gains(np.array([0.3, 0.4], dtype=np.float32))
    fast = env.evaluate_constant(gains, seed=5)
    loop = env.run_policy(lambda _obs: env.gains_to_action(gains), 5, gains)
    np.testing.assert_allclose(fast.penalties, loop.penalties, rtol=1e-7, atol=0)
    assert fast.penalties.size == env.n_windows == 60


@pytest.mark.parametrize("action, message", [
    ([np.nan, 0.0, 0.0], "finite"),
    ([0.0, 0.0], r"shape \(3,\)"),
    (np.zeros((3, 1)), r"shape \(3,\)"),
    (["x", 0, 0], "3 numbers"),
])
def test_bad_actions_are_clear_value_errors(action, message):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_render_is_an_rgb_uint8_image():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    for image in (env.render(), (env.step(ACTIONS[1]), env.render())[1]):
        assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8


@pytest.mark.parametrize("kwargs, message", [
    (dict(window_s=0.7), "whole number of window_s"),
    (dict(window_s=0.001), "whole number"),
    (dict(window_s=0.5125), "whole number .* of samples"),
    (dict(segment_s=(3.0, 1.0)), "segment_s"),
    (dict(transition_s=-1.0), "transition_s"),
    (dict(initial_gains=[1.0, 2.0]), "initial_gains"),
    (dict(initial_gains=[1e5, 1.0, 1.0]), "inside the bounds"),
    (dict(speed_range=(0.0, 10.0)), "speed_range"),
    (dict(sensors="none"), "sensors"),
    (dict(plant="rigid"), "unknown plant"),
    (dict(plant="half-car"), "constant speed"),
    (dict(vehicle=3), "vehicle must be"),
])
def test_bad_arguments_are_clear_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make(**kwargs)


def test_window_reward_ranks_gains_as_the_static_penalty_does_on_the_same_drives():
    """One metric: on drives of one condition each (one segment), the mean window penalty
    and the static TimeDomainPenalty on the same drives rank random gains alike."""
    from scipy.stats import spearmanr

    env = AdaptiveGainEnv(sensors="sprung", duration=10.0, fs=100.0,
                          segment_s=(100.0, 100.0), transition_s=0.0)
    seeds = range(4)
    drives = []
    for seed in seeds:
        env.reset(seed=seed)
        drives.append(env.drive)
    road_set = road_env.RoadSet(
        fs=env.fs, sensors="sprung", road=np.array([d.road for d in drives]),
        measured=np.array([d.measured for d in drives]),
        speeds=np.array([d.speed[0] for d in drives]),
        classes=tuple(d.classes[0] for d in drives), cars=tuple(d.car for d in drives))
    assert len(set(road_set.classes)) > 1
    static = road_env.TimeDomainPenalty(road_set, env.car, highpass=env.highpass,
                                        transient_s=env.window_s, tail_s=0.0)
    gains = env.bounds.to_physical(np.random.default_rng(0).uniform(-1, 1, (20, 2)))
    window = [np.mean([env.evaluate_constant(g, s).mean_penalty for s in seeds])
              for g in gains]
    rho = spearmanr(static.batch(gains), window)[0]
    assert rho >= 0.9, rho  # measured 1.0 here
