# These tests check numpy's legacy global generator, which stable-baselines3 seeds.
# ruff: noqa: NPY002
"""The ``rl`` plug-in: PPO on AdaptiveGain-v0, exported exactly to a numpy MLPPolicy."""

import random

import numpy as np
import pytest
import torch
from optimizer_helpers import SMALL, log_sphere

from optimizers import Problem, registry
from optimizers.adaptive import AdaptiveTest, make_env, policy_callable, test_seeds
from optimizers.problem import build_problem
from road_env import GainBounds
from road_env.features import FeatureSpec
from road_env.policy import MLPPolicy

#: The sprung accelerometer alone (the comparison's default) on the small problem.
SETTINGS = SMALL.with_(sensors="sprung")
TINY = {"n_steps": 256, "batch_size": 64}
#: A schedule of few, short cells: the teacher in a few seconds.
SMALL_TEACHER = {"teacher_options": {"n_speeds": 2, "cell_drives": 4, "cell_s": 5.0,
                                     "cell_budget": 12}}


def problem_bounds() -> GainBounds:
    return SETTINGS.bounds


@pytest.fixture(scope="module")
def problem():
    return build_problem(SETTINGS)


@pytest.fixture(scope="module")
def trained(problem):
    """A few thousand windows of training (8 s drives, 200 Hz): a few seconds."""
    optimizer = registry.create("rl", timesteps=2048, **TINY, **SMALL_TEACHER)
    return optimizer, optimizer.optimize(problem, 60, seed=0)


@pytest.fixture(scope="module")
def residual(problem):
    """Without a teacher: corrections of nelder-mead's base gains."""
    optimizer = registry.create("rl", timesteps=1024, teacher=None, residual=0.5, **TINY)
    return optimizer, optimizer.optimize(problem, 60, seed=0)


def test_result_is_an_exported_policy_with_its_base_static_gains(problem, trained):
    optimizer, result = trained
    assert isinstance(result.policy, MLPPolicy) and result.is_policy
    assert result.policy.features == make_env(SETTINGS).feature_spec
    assert result.policy.bounds.sensors == "sprung" and result.policy.output == "select"
    # The actor chooses among the schedule's cells' gains and the base gains.
    choices = result.policy.choices
    assert choices.shape[1] == 2 and choices.shape[0] >= 2
    assert np.isclose(choices, problem.bounds.to_unit(result.gains), atol=1e-6).all(1).any()
    # The whole budget went to the teacher's base gains (nelder-mead's, which may converge
    # before the budget is spent).
    assert 5 < result.evaluations == result.history.size <= 60 and result.budget == 60
    assert result.info["timesteps"] == 2048 and result.info["algorithm"] == "PPO"
    # The reported penalty is the training penalty of the reported static gains.
    assert result.penalty == pytest.approx(problem.objective(result.gains[None, :])[0])
    assert GainBounds("sprung").contains(result.gains)
    # Of the cloned and the refined policy, the one better on the validation drives.
    validation = result.info["validation"]
    chosen = validation["chosen"]
    assert validation[chosen] == min(validation["cloned"], validation["refined"])
    assert result.policy is {"cloned": optimizer.cloned_policy,
                             "refined": optimizer.refined_policy}[chosen]
    assert result.info["clone_accuracy"] >= 0.9


def test_the_cloned_actor_acts_like_its_teacher(problem, trained):
    """Behaviour cloning: on drives it never saw, the cloned actor's choice is the
    schedule's on most windows (the schedule driving)."""
    from optimizers.schedule import GainSchedule

    optimizer, result = trained
    scratch = build_problem(SETTINGS)
    scratch.start(60)
    # The same seed and options: the same teacher.
    teacher = GainSchedule(**SMALL_TEACHER["teacher_options"]).search(scratch, 0)
    env = make_env(SETTINGS, initial_gains=result.gains)
    agree = []
    for seed in (5, 6):
        observation, _ = env.reset(seed=seed)
        done = False
        while not done:
            wanted = teacher.unit_action(observation)
            agree.append(np.allclose(optimizer.cloned_policy.unit_action(observation), wanted,
                                     atol=1e-6))
            observation, *_, terminated, truncated, _ = env.step(wanted.astype(np.float32))
            done = terminated or truncated
    assert np.mean(agree) >= 0.8


def test_static_gains_beat_random_gains(problem, trained):
    """The base gains (nelder-mead's) and, without them, the policy's typical gains beat
    the median of uniformly random gains in the box (what random search draws)."""
    _, result = trained
    unit = np.random.default_rng(0).uniform(-1.0, 1.0, (64, problem.dimension))
    random_median = float(np.median(problem.objective(problem.bounds.to_physical(unit))))
    assert result.penalty < random_median  # the base gains (nelder-mead's)
    # Without base gains the policy's typical gains are its static gains.
    whole_box = {"teacher": None, "residual": None, "polish": False, **TINY}
    trained_typical = registry.create("rl", timesteps=2048, **whole_box).optimize(
        problem, 60, seed=0)
    assert trained_typical.evaluations == 5
    assert trained_typical.penalty < random_median
    # (In the wide box 2048 windows no longer beat the policy after one PPO update, 0.133
    # against 0.122 here: training the whole box's gains needs far more windows.)


def test_numpy_policy_acts_like_the_trained_model(trained):
    """The exported MLPPolicy's actions equal model.predict(deterministic=True) to 1e-5."""
    optimizer, result = trained
    env = make_env(SETTINGS)
    observations = []
    act = policy_callable(result.policy, env)
    observation, _ = env.reset(seed=123)
    for _ in range(8):
        observations.append(observation)
        observation, *_ = env.step(act(observation))
    rng = np.random.default_rng(0)
    box = env.observation_space
    observations += list(rng.uniform(box.low, box.high, (32, box.shape[0])).astype(np.float32))
    observations = np.array(observations)
    normalised = optimizer.vec_normalize.normalize_obs(observations)
    indices, _ = optimizer.model.predict(normalised, deterministic=True)
    policy = optimizer.refined_policy  # the actor after PPO: a choice among gain sets
    np.testing.assert_array_equal(policy.unit_action(observations), policy.choices[indices])
    assert len(set(indices.tolist())) > 1  # the choice does depend on the input


def test_numpy_residual_policy_acts_like_the_trained_model(residual):
    optimizer, result = residual
    env = make_env(SETTINGS)
    box = env.observation_space
    observations = np.random.default_rng(1).uniform(box.low, box.high,
                                                    (32, box.shape[0])).astype(np.float32)
    normalised = optimizer.vec_normalize.normalize_obs(observations)
    expected, _ = optimizer.model.predict(normalised, deterministic=True)
    policy = result.policy  # the actor corrects the base gains: offset + scale * action
    assert policy.output_scale == 0.5
    np.testing.assert_allclose(policy.output_offset, problem_bounds().to_unit(result.gains))
    expected = np.clip(policy.output_offset + 0.5 * expected, -1.0, 1.0)
    np.testing.assert_allclose(policy.unit_action(observations), expected, atol=1e-5)
    assert np.ptp(expected, axis=0).max() > 1e-3  # the actions do depend on the input


def test_same_seed_same_policy_other_seed_other_policy(problem):
    def run(seed):
        return registry.create("rl", timesteps=512, teacher_windows=128, clone_epochs=50,
                               validation_drives=2, **TINY, **SMALL_TEACHER).optimize(
            problem, 10, seed=seed)

    first, again, other = run(3), run(3), run(4)
    for a, b in zip(first.policy.layers, again.policy.layers, strict=True):
        np.testing.assert_array_equal(a.weights, b.weights)
        np.testing.assert_array_equal(a.bias, b.bias)
    np.testing.assert_array_equal(first.policy.input_mean, again.policy.input_mean)
    np.testing.assert_array_equal(first.gains, again.gains)
    np.testing.assert_array_equal(first.history, again.history)
    assert not np.array_equal(first.policy.layers[0].weights, other.policy.layers[0].weights)


def test_global_generators_and_torch_threads_are_restored(problem):
    np.random.seed(1234)
    random.seed(99)
    torch.manual_seed(5)
    threads = torch.get_num_threads()
    before = (np.random.get_state()[1].copy(), random.getstate(), torch.get_rng_state())
    registry.create("rl", timesteps=256, teacher=None, **TINY).optimize(problem, 3, seed=0)
    np.testing.assert_array_equal(np.random.get_state()[1], before[0])
    assert random.getstate() == before[1]
    assert torch.equal(torch.get_rng_state(), before[2])
    assert torch.get_num_threads() == threads


def test_training_leaves_no_log_folder_behind(problem, tmp_path, monkeypatch):
    # stable-baselines3's default logger makes an empty $TMPDIR/SB3-<time> per run.
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    registry.create("rl", timesteps=256, teacher=None, **TINY).optimize(problem, 3, seed=0)
    assert not list(tmp_path.glob("SB3-*"))


def test_a_problem_without_settings_is_refused():
    problem = Problem(GainBounds("both"), log_sphere)
    with pytest.raises(ValueError, match="TrainingObjective"):
        registry.create("rl", timesteps=256).optimize(problem, 5, seed=0)


@pytest.mark.parametrize("kwargs, match", [
    ({"timesteps": 0}, "timesteps"), ({"gamma": 1.5}, "gamma"),
    ({"net_arch": (32, 0)}, "net_arch"), ({"learning_rate": -1.0}, "learning_rate")])
def test_options_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        registry.create("rl", **kwargs)


def test_policy_must_match_the_environment(trained):
    _, result = trained
    env = make_env(SETTINGS)
    other = make_env(SETTINGS.with_(h_range=(0.1, 100.0)))
    with pytest.raises(ValueError, match="gain bounds"):
        policy_callable(result.policy, other)
    coarse = AdaptiveTest(SETTINGS, n_drives=1, duration=5.0)
    coarse.env.feature_spec = FeatureSpec(bands_hz=((1.0, 10.0),))
    with pytest.raises(ValueError, match="features"):
        coarse.score_policy(result.policy)
    assert policy_callable(result.policy, env)(env.reset(seed=0)[0]).dtype == np.float32


def test_held_out_seeds_are_fixed_distinct_and_not_the_training_ones():
    seeds = test_seeds(SETTINGS, 8)
    assert seeds == test_seeds(SETTINGS, 8) and len(set(seeds)) == 8
    assert test_seeds(SETTINGS.with_(test_seed=7), 8) != seeds
    from optimizers.adaptive import training_seed

    assert not {training_seed(SETTINGS, s) for s in range(20)} & set(seeds)


def test_constant_policy_on_the_held_out_drives_is_the_env_constant_policy():
    test = AdaptiveTest(SETTINGS, n_drives=2, duration=5.0)
    gains = np.array([1.0, 2.0])
    score = test.score_constant(gains)
    env = make_env(SETTINGS, 5.0)
    drives = [env.evaluate_constant(gains, s) for s in test.seeds]
    assert score.penalty == pytest.approx(np.mean([d.penalties for d in drives]), rel=1e-12)
    assert score.relative_rms_percent == pytest.approx(
        100 * np.mean([d.relative_rms for d in drives]), rel=1e-12)
    assert not score.adaptive and score.unstable == 0 and score.per_drive.shape == (2,)


@pytest.mark.parametrize("kind", ["trained", "residual"])
def test_the_runtime_chooses_the_gains_the_environment_chose(kind, request):
    """Env (training) and runtime (deployment) feed the policy the same features: on the
    same measurements and speeds, the streaming recoverer switches to the same gains
    (a choice among gain sets, or corrections of base gains)."""
    from road_env.gainfile import GainFile
    from road_env.runtime import StreamingRecoverer

    _, result = request.getfixturevalue(kind)
    env = make_env(SETTINGS, 6.0)
    for seed in range(11, 31):  # a drive on which the choice changes
        drive = env.run_policy(policy_callable(result.policy, env), seed=seed)
        if np.ptp(np.log(drive.gains), axis=0).max() > 1e-3:
            break
    start = env.initial_gains  # the gains of the env's lead-in window
    recoverer = StreamingRecoverer(GainFile.create(SETTINGS.car, "sprung", start[0],
                                                   start[1:], SETTINGS.fs,
                                                   policy=result.policy))
    window = env.window
    measured, speed = env.drive.measured.T, env.drive.speed
    chosen = []
    for k in range(drive.gains.shape[0]):
        span = slice(k * window, (k + 1) * window)
        recoverer.push(measured[span], speed=speed[span])
        chosen.append(recoverer.gains.copy())
    # After window k (0: the lead-in) the runtime's next gains are the env's for k + 1.
    np.testing.assert_allclose(np.array(chosen), drive.gains, rtol=1e-6)
    assert np.ptp(np.log(drive.gains), axis=0).max() > 1e-3  # the gains did change


def test_a_policy_that_always_chooses_the_base_gains_scores_exactly_them(trained):
    """A selection policy whose scores always favour the base gains' row is those gains
    held: the choice, lead-in and float32 action path add nothing of their own."""
    _, result = trained
    policy = result.policy
    base = int(np.flatnonzero(np.isclose(policy.choices, policy.bounds.to_unit(result.gains),
                                         atol=1e-6).all(1))[0])
    *hidden, head = policy.layers
    bias = np.zeros_like(head.bias)
    bias[base] = 1.0
    always = type(head)(np.zeros_like(head.weights), bias, head.activation)
    still = MLPPolicy(features=policy.features, bounds=policy.bounds,
                      layers=(*hidden, always), input_mean=policy.input_mean,
                      input_std=policy.input_std, window_s=policy.window_s,
                      output="select", input_clip=policy.input_clip,
                      choices=policy.choices)
    test = AdaptiveTest(SETTINGS, n_drives=2, duration=5.0)
    np.testing.assert_allclose(test.score_policy(still, result.gains).per_drive,
                               test.score_constant(result.gains).per_drive, rtol=1e-6)


def test_a_zero_correction_policy_scores_exactly_its_base_gains(residual):
    """The trained policy with its last layer zeroed (no correction) is its base gains.

    The offset, scale, lead-in and float32 action path of the adapting score must reduce
    to the constant score of the base gains on the same drives, so any gap between the
    adapting policy and its base gains is the policy's choice, not the plumbing's.
    """
    _, result = residual
    policy = result.policy
    *hidden, head = policy.layers
    zero = type(head)(np.zeros_like(head.weights), np.zeros_like(head.bias), head.activation)
    still = MLPPolicy(features=policy.features, bounds=policy.bounds,
                      layers=(*hidden, zero), input_mean=policy.input_mean,
                      input_std=policy.input_std, window_s=policy.window_s,
                      output=policy.output, input_clip=policy.input_clip,
                      output_offset=policy.output_offset, output_scale=policy.output_scale)
    test = AdaptiveTest(SETTINGS, n_drives=2, duration=5.0)
    adapting = test.score_policy(still, result.gains)
    constant = test.score_constant(result.gains)
    np.testing.assert_allclose(adapting.per_drive, constant.per_drive, rtol=1e-6)
    assert adapting.adaptive and not constant.adaptive
