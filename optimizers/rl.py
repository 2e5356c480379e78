"""``rl``: a stable-baselines3 PPO agent that learns adaptive gains on ``AdaptiveGain-v0``.

Why PPO and not SAC
-------------------
One environment step is one 1 s window of observer simulation (a few milliseconds). PPO
collects a rollout and then makes a few epochs of minibatch updates, so its gradient work
per environment step is small and fixed; SAC makes a gradient update of three networks
after *every* step, which on 2 CPU cores costs several times the simulation itself. PPO is
also robust to its hyper-parameters at small budgets, and its deterministic action (the
Gaussian mean, clipped to the box) is a plain MLP that exports exactly to
:class:`road_env.MLPPolicy` (``output="clip"``).

Budget
------
RL consumes environment steps (decision windows), not penalty evaluations, so the two
budgets are separate and both are reported:

* ``timesteps`` (default :data:`DEFAULT_TIMESTEPS`) windows of training, on drives of the
  problem's duration drawn from the problem's car, sensors, randomisation, sample rate and
  gain bounds (:func:`optimizers.adaptive.make_env`); sized so that the default comparison,
  every optimiser included, stays within 3 minutes on 2 cores.
* Of the static budget of penalty evaluations, ``typical_drives + 1`` go first: after
  training, the deterministic policy drives ``typical_drives`` training drives; the median
  gains (in the unit box) of each drive, and of all windows together, are the policy's
  *typical gains*, evaluated on the training objective like any optimiser's candidates.
  With ``polish`` (default) the rest of the budget goes to a Nelder-Mead from the best of
  them; the best point found is :attr:`Result.gains` (the static gains that go beside the
  policy in a gain file, and the runtime's starting gains); :attr:`Result.penalty` and the
  history are those evaluations', so they are honest training penalties of static gains.

Determinism
-----------
Training runs on the CPU with one torch thread and one BLAS thread (restored afterwards;
BLAS threads only slow the environment's small matrix functions, by ~3x on a busy
machine), seeded from the problem's ``train_seed`` and the run's seed; Python's, numpy's
and torch's global generators are restored afterwards, so the caller's streams are not
disturbed. The same seed gives the same policy.
"""

from __future__ import annotations

import contextlib
import random
from collections.abc import Sequence
from typing import Any

import numpy as np

from optimizers.adaptive import make_env, policy_callable, training_seed
from optimizers.base import BudgetExhausted, Optimizer, Problem
from optimizers.behaviour_cloning import clone_into_actor, nearest_choice, teacher_dataset
from optimizers.nelder_mead import NelderMead, nelder_mead
from optimizers.problem import TrainingObjective
from optimizers.registry import registry
from optimizers.schedule import GainSchedule
from road_env.policy import DenseLayer, MLPPolicy

__all__ = ["DEFAULT_TIMESTEPS", "PPOAdaptiveGain", "export_policy"]

#: Training windows per run in a default comparison (see the module docstring): with a
#: teacher, 4096 and 8192 windows end alike on the default problem's held-out changing
#: drives (window penalty 0.04081 and 0.04056, the schedule 0.04084), and the comparison
#: must fit in 3 minutes on 2 cores.
DEFAULT_TIMESTEPS = 4096
#: Policies the actor can be cloned from before PPO (None: from scratch).
TEACHERS = ("schedule", None)
#: Domain-separation words of the teacher's, the validation and the typical drives' seeds.
_TEACHER_WORD = 0x7EAC
_VALIDATION_WORD = 0x7A1D
_TYPICAL_WORD = 0x7E


def drive_seeds(settings: Any, seed: int, word: int, n: int) -> list[int]:
    """``n`` drive seeds of a run's own purpose ``word``, from the settings' training seed."""
    words = np.random.SeedSequence([settings.train_seed, seed, word]).generate_state(n)
    return [int(w) for w in words]


def _torch_activation_name(module: Any) -> str:
    import torch

    names = {torch.nn.Tanh: "tanh", torch.nn.ReLU: "relu"}
    for cls, name in names.items():
        if isinstance(module, cls):
            return name
    raise ValueError(f"cannot export the activation {type(module).__name__}; "
                     f"only {', '.join(c.__name__ for c in names)}")


def export_policy(model: Any, vec_normalize: Any, env: Any,
                  output_offset: np.ndarray | None = None,
                  output_scale: float = 1.0, choices: np.ndarray | None = None) -> MLPPolicy:
    """The deterministic actor of a trained PPO model as a numpy :class:`MLPPolicy`.

    ``policy_net``'s Linear layers become DenseLayers with the activation that follows
    each, ``action_net`` an ``"identity"`` layer; the output is clipped to ``[-1, 1]`` as
    ``model.predict(obs, deterministic=True)`` clips the Gaussian mean. With a
    ``VecNormalize`` its observation mean, ``sqrt(var + epsilon)`` and ``clip_obs`` become
    the policy's normalisation. ``output_offset`` and ``output_scale``: the actor corrects
    base gains (:class:`AboutBase`). ``choices``: the actor is categorical over these
    unit-box gain sets (:class:`SelectGains`), exported as ``output="select"``, the
    most likely choice (``model.predict(obs, deterministic=True)``).
    """
    import torch

    layers: list[DenseLayer] = []
    modules = list(model.policy.mlp_extractor.policy_net)
    for i, module in enumerate(modules):
        if isinstance(module, torch.nn.Linear):
            following = modules[i + 1] if i + 1 < len(modules) else None
            activation = ("identity" if following is None or isinstance(following,
                                                                          torch.nn.Linear)
                          else _torch_activation_name(following))
            layers.append(DenseLayer(module.weight.detach().cpu().numpy().astype(float),
                                     module.bias.detach().cpu().numpy().astype(float),
                                     activation))
    head = model.policy.action_net
    layers.append(DenseLayer(head.weight.detach().cpu().numpy().astype(float),
                             head.bias.detach().cpu().numpy().astype(float), "identity"))
    n = env.observation_space.shape[0]
    if vec_normalize is not None and vec_normalize.norm_obs:
        mean = np.array(vec_normalize.obs_rms.mean, dtype=float)  # copies: training goes on
        std = np.sqrt(np.array(vec_normalize.obs_rms.var, dtype=float)
                      + vec_normalize.epsilon)
        clip: float | None = float(vec_normalize.clip_obs)
    else:
        mean, std, clip = np.zeros(n), np.ones(n), None
    return MLPPolicy(features=env.feature_spec, bounds=env.bounds, layers=tuple(layers),
                     input_mean=mean, input_std=std, window_s=env.window_s,
                     output="clip" if choices is None else "select", input_clip=clip,
                     output_offset=output_offset, output_scale=output_scale, choices=choices)


class AboutBase:
    """Wrap an AdaptiveGain env so that actions correct base gains.

    The agent's action ``a`` in ``[-1, 1]^d`` becomes the env action
    ``clip(base + scale * a, -1, 1)``: at ``a = 0`` the base gains (the best static gains),
    and the policy learns only where to leave them, within ``scale`` of the unit box.
    """

    def __new__(cls, env: Any, base_unit: np.ndarray, scale: float) -> Any:
        import gymnasium as gym

        class _AboutBase(gym.ActionWrapper):
            def action(self, action: np.ndarray) -> np.ndarray:
                return np.clip(base_unit + scale * np.clip(action, -1.0, 1.0), -1.0,
                               1.0).astype(np.float32)

        return _AboutBase(env)


class SelectGains:
    """Wrap an AdaptiveGain env so that an action is the index of one of ``choices``.

    ``choices`` are gain sets in the unit box, ``(k, d)``: the action space becomes
    ``Discrete(k)`` and action ``i`` sets the gains ``choices[i]``.
    """

    def __new__(cls, env: Any, choices: np.ndarray) -> Any:
        import gymnasium as gym

        table = np.asarray(choices, dtype=np.float32)

        class _SelectGains(gym.ActionWrapper):
            def __init__(self, inner: Any) -> None:
                super().__init__(inner)
                self.action_space = gym.spaces.Discrete(len(table))

            def action(self, action: Any) -> np.ndarray:
                return table[int(action)]

        return _SelectGains(env)


def teacher_choices(teacher: Any, base_unit: np.ndarray) -> np.ndarray:
    """The distinct gain sets of a schedule's table, and the base gains, in the unit box."""
    rows = np.vstack([np.asarray(teacher.table, dtype=float).reshape(-1, base_unit.size),
                      base_unit[None, :]])
    return np.unique(rows.astype(np.float32).astype(float), axis=0)


class _GlobalRandomness:
    """Save Python's, numpy's and torch's global generators and torch's thread count."""

    def __enter__(self) -> _GlobalRandomness:
        import torch

        self._python = random.getstate()
        # stable-baselines3 seeds numpy's legacy global generator: put the caller's back.
        self._numpy = np.random.get_state()  # noqa: NPY002
        self._torch = torch.get_rng_state()
        self._threads = torch.get_num_threads()
        torch.set_num_threads(1)
        return self

    def __exit__(self, *exc: object) -> None:
        import torch

        random.setstate(self._python)
        np.random.set_state(self._numpy)  # noqa: NPY002
        torch.set_rng_state(self._torch)
        torch.set_num_threads(self._threads)


@registry.register("rl")
class PPOAdaptiveGain(Optimizer):
    """PPO (stable-baselines3) on ``AdaptiveGain-v0`` built from the problem's settings.

    Parameters
    ----------
    timesteps : int
        Training windows (environment steps).
    n_steps, batch_size, n_epochs, learning_rate, gamma, gae_lambda, ent_coef
        PPO's settings. ``gamma`` is low (0.5): an action sets the gains of the next
        window, whose penalty is its reward; later windows depend on it only through the
        observer's state (its transient after a switch). Measured on the default problem
        (seed 0, 8192 windows, held-out changing drives): gamma 0.9 gave a mean window
        penalty 4 % above the policy's own typical gains held constant, 0.5 and 0.3 within
        0.3-0.7 %; a learning rate of 3e-4 instead of 1e-3 was worse (6 %).
    net_arch : sequence of int
        Hidden layers of the actor and of the critic (tanh).
    log_std_init : float
        Initial log standard deviation of the actions in the unit box (-1: about a third
        of the box, so early exploration does not sweep the gains over decades).
    normalize : bool
        Normalise observations and rewards with ``VecNormalize`` (exported with the policy).
    typical_drives : int
        Training drives that give the policy's typical static gains (see the module
        docstring); ``typical_drives + 1`` penalty evaluations.
    episode_s : float, optional
        Seconds per training drive; the problem's duration by default.
    polish : bool
        Without ``residual``: spend the rest of the budget on a Nelder-Mead from the best
        typical gains, so the policy's static gains are tuned like any optimiser's.
    teacher : {"schedule", None}
        ``"schedule"`` (default): the whole budget goes to ``schedule`` (nelder-mead's base
        gains, then static gains per road class and speed cell). The actor is categorical:
        each window it chooses one of the schedule's gain sets or the base gains
        (:class:`SelectGains`; exported as ``output="select"``). It is first fitted to the
        schedule's choices on ``teacher_windows`` windows of training drives (behaviour
        cloning, :mod:`optimizers.behaviour_cloning`), then PPO refines it on the window
        reward. Of the cloned and the refined policy, the one with the lower mean window
        penalty on ``validation_drives`` further training drives (never the test's) is the
        result (``Result.info["validation"]``, with the teacher's own for reference). The
        lead-in starts from the base gains.
    teacher_windows, validation_drives : int
        Windows the teacher drives for the cloning (1024: with 16 drives of 8 s the clone
        agreed with the schedule on 72 % of other drives' windows, with 48 on all), and
        drives of the choice.
    clone_epochs, clone_smoothing
        Passes of the cloning over the teacher's windows, and its label smoothing (the
        probability the cloned actor keeps on the other choices: PPO's exploration).
    teacher_options : dict, optional
        Options of the teacher's :class:`optimizers.schedule.GainSchedule`.
    residual : float or None
        Without a teacher. A number: first the whole budget goes to ``nelder-mead`` for the
        base gains; the policy then learns corrections of them within ``residual`` of the
        unit box (:class:`AboutBase`; exported as ``output_offset``, ``output_scale``), and
        its lead-in starts from them. None (default): the policy chooses gains in the whole
        box.
    """

    trains_policy = True

    def __init__(self, timesteps: int = DEFAULT_TIMESTEPS, n_steps: int = 512,
                 batch_size: int = 64, n_epochs: int = 10, learning_rate: float = 1e-3,
                 gamma: float = 0.5, gae_lambda: float = 0.5, ent_coef: float = 0.0,
                 net_arch: Sequence[int] = (32, 32), log_std_init: float = -1.0,
                 normalize: bool = True, typical_drives: int = 4,
                 episode_s: float | None = None, polish: bool = True,
                 teacher: str | None = "schedule", teacher_windows: int = 1024,
                 validation_drives: int = 8, clone_epochs: int = 300,
                 clone_smoothing: float = 0.1, teacher_options: dict | None = None,
                 residual: float | None = None) -> None:
        super().__init__(timesteps=timesteps, n_steps=n_steps, batch_size=batch_size,
                         n_epochs=n_epochs, learning_rate=learning_rate, gamma=gamma,
                         gae_lambda=gae_lambda, ent_coef=ent_coef, net_arch=tuple(net_arch),
                         log_std_init=log_std_init, normalize=normalize,
                         typical_drives=typical_drives, episode_s=episode_s,
                         polish=bool(polish), teacher=teacher,
                         teacher_windows=teacher_windows, validation_drives=validation_drives,
                         clone_epochs=clone_epochs, clone_smoothing=float(clone_smoothing),
                         teacher_options=dict(teacher_options or {}), residual=residual)
        if teacher is not None:
            GainSchedule(**self.options["teacher_options"])  # its options checked now
        if not 0 <= float(clone_smoothing) < 1:
            raise ValueError(f"rl: clone_smoothing must be in [0, 1), got {clone_smoothing!r}")
        if residual is not None and not 0 < float(residual) <= 2:
            raise ValueError(f"rl: residual must be in (0, 2] or None, got {residual!r}")
        if teacher not in TEACHERS:
            raise ValueError(f"rl: teacher must be one of {list(TEACHERS)}, got {teacher!r}")
        if teacher is not None and residual is not None:
            raise ValueError("rl: residual corrects static base gains, a teacher is a policy: "
                             "give one of them (teacher=None for residual)")
        self.check_positive_ints("timesteps", "n_steps", "batch_size", "n_epochs",
                                 "typical_drives", "teacher_windows", "validation_drives",
                                 "clone_epochs")
        if not all(isinstance(w, (int, np.integer)) and w > 0 for w in net_arch):
            raise ValueError(f"rl: net_arch must be positive layer widths, got {net_arch!r}")
        for name in ("gamma", "gae_lambda"):
            if not 0 < float(self.options[name]) <= 1:
                raise ValueError(f"rl: {name} must be in (0, 1], got {self.options[name]!r}")
        if not float(learning_rate) > 0:
            raise ValueError(f"rl: learning_rate must be positive, got {learning_rate!r}")
        self.model: Any = None
        self.vec_normalize: Any = None
        #: With a teacher: the cloned policy before PPO, and the refined one after it.
        self.cloned_policy: MLPPolicy | None = None
        self.refined_policy: MLPPolicy | None = None
        self._validation: dict[str, float] = {}
        self._clone_accuracy: float | None = None

    def _settings(self, problem: Problem):
        objective = problem.objective
        if not isinstance(objective, TrainingObjective):
            raise ValueError(
                f"rl trains on AdaptiveGain-v0 built from the problem's settings, so the "
                f"problem's objective must be an optimizers.problem.TrainingObjective "
                f"(build_problem(settings) without objective=), got "
                f"{type(objective).__name__}")
        if objective.settings.method != "observer":
            raise ValueError(f"rl: the adaptive policy chooses observer gains; method "
                             f"{objective.settings.method!r} is not supported (its gain files "
                             f"hold no policy)")
        return objective.settings

    def train(self, settings: Any, seed: int, base_unit: np.ndarray | None = None,
              teacher: Any = None, initial_gains: np.ndarray | None = None) -> MLPPolicy:
        """Train on ``settings``' drives and return the exported numpy policy.

        With ``base_unit`` the actions correct those base gains (``residual`` option).
        With ``teacher`` (a policy) the actor is cloned from it first
        (:attr:`cloned_policy`), every drive's lead-in on ``initial_gains``.
        """
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
        from threadpoolctl import threadpool_limits

        o = self.options
        base = None if base_unit is None else make_env(settings).bounds.to_physical(base_unit)
        base = initial_gains if base is None else base
        env = make_env(settings, o["episode_s"], base)

        choices = None if teacher is None else teacher_choices(
            teacher, env.bounds.to_unit(base))

        def make() -> Any:
            inner = make_env(settings, o["episode_s"], base)
            if base_unit is not None:
                inner = AboutBase(inner, base_unit, float(o["residual"]))
            if choices is not None:
                inner = SelectGains(inner, choices)
            return Monitor(inner)

        with _GlobalRandomness(), threadpool_limits(limits=1):
            venv = DummyVecEnv([make])
            if o["normalize"]:
                venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=o["gamma"])
            model = PPO("MlpPolicy", venv, n_steps=o["n_steps"], batch_size=o["batch_size"],
                        n_epochs=o["n_epochs"], learning_rate=o["learning_rate"],
                        gamma=o["gamma"], gae_lambda=o["gae_lambda"], ent_coef=o["ent_coef"],
                        policy_kwargs={"net_arch": {"pi": list(o["net_arch"]),
                                                    "vf": list(o["net_arch"])},
                                       "activation_fn": torch.nn.Tanh,
                                       "log_std_init": o["log_std_init"]},
                        seed=training_seed(settings, seed), device="cpu", verbose=0)
            # A logger that writes nothing: SB3's default makes an empty
            # $TMPDIR/SB3-<time> folder for every training run.
            model.set_logger(Logger(folder=None, output_formats=[]))
            if teacher is not None:
                observations, actions = teacher_dataset(
                    env, policy_callable(teacher, env),
                    drive_seeds(settings, seed, _TEACHER_WORD,
                                -(-o["teacher_windows"] // env.n_windows)), base)
                self._clone_accuracy = clone_into_actor(
                    model, venv if o["normalize"] else None, observations,
                    nearest_choice(actions, choices), epochs=o["clone_epochs"],
                    smoothing=o["clone_smoothing"], seed=training_seed(settings, seed))
                self.cloned_policy = export_policy(model, venv if o["normalize"] else None,
                                                   env, choices=choices)
            model.learn(total_timesteps=o["timesteps"], callback=self._progress_callback())
        self.model = model
        self.vec_normalize = venv if o["normalize"] else None
        if self.vec_normalize is not None:
            self.vec_normalize.training = False
        scale = 1.0 if base_unit is None else float(o["residual"])
        return export_policy(model, self.vec_normalize, env, base_unit, scale, choices)

    def training_steps(self) -> int:
        return int(self.options["timesteps"])

    def _progress_callback(self) -> Any:
        """An SB3 callback that reports the timesteps done to :attr:`training_progress`."""
        report = self.training_progress
        if report is None:
            return None
        from stable_baselines3.common.callbacks import BaseCallback

        total = int(self.options["timesteps"])

        class Report(BaseCallback):
            def _on_step(self) -> bool:
                if self.num_timesteps % 64 == 0 or self.num_timesteps >= total:
                    report(min(self.num_timesteps, total), total)
                return True

        return Report()

    def typical_gains(self, policy: MLPPolicy, settings: Any, seed: int) -> np.ndarray:
        """Candidate static gains in the unit box: the policy's median per drive, and overall.

        Returns ``(typical_drives + 1, d)``.
        """
        env = make_env(settings, self.options["episode_s"])
        act = policy_callable(policy, env)
        seeds = drive_seeds(settings, seed, _TYPICAL_WORD, self.options["typical_drives"])
        units = [env.bounds.to_unit(env.run_policy(act, w).gains) for w in seeds]
        per_drive = [np.median(u, axis=0) for u in units]
        return np.array([*per_drive, np.median(np.concatenate(units), axis=0)])

    def validation_penalties(self, policies: dict[str, Any], settings: Any, seed: int,
                             initial_gains: np.ndarray | None) -> dict[str, float]:
        """Mean window penalty of each policy on the run's validation drives (training
        drives of their own seeds, never the test's), all on one environment, which keeps
        the drives of those seeds: each is drawn and simulated once."""
        env = make_env(settings, self.options["episode_s"])
        seeds = drive_seeds(settings, seed, _VALIDATION_WORD, self.options["validation_drives"])
        penalties = {}
        for name, policy in policies.items():
            act = policy_callable(policy, env)
            penalties[name] = float(np.mean(np.concatenate(
                [env.run_policy(act, s, initial_gains).penalties for s in seeds])))
        return penalties

    def search(self, problem: Problem, seed: int) -> MLPPolicy:
        settings = self._settings(problem)
        if self.options["teacher"] == "schedule":
            # nelder-mead's base gains, then the cells
            teacher = GainSchedule(**self.options["teacher_options"]).search(problem, seed)
            base = problem.bounds.to_physical(problem.best_unit)
            self.refined_policy = self.train(settings, seed, teacher=teacher,
                                             initial_gains=base)
            candidates = {"cloned": self.cloned_policy, "refined": self.refined_policy}
            self._validation = self.validation_penalties(candidates | {"teacher": teacher},
                                                         settings, seed, base)
            chosen = min(candidates, key=self._validation.__getitem__)
            self._validation["chosen"] = chosen  # type: ignore[assignment]
            return candidates[chosen]
        if self.options["residual"] is not None:
            with contextlib.suppress(BudgetExhausted):
                NelderMead().search(problem, seed)
            return self.train(settings, seed, problem.best_unit)
        policy = self.train(settings, seed)
        candidates = self.typical_gains(policy, settings, seed)
        problem.evaluate_unit(candidates[:problem.remaining])
        if self.options["polish"] and problem.remaining > 0:
            # The static gains beside the policy (its base gains) deserve the same search
            # as any optimiser's: a Nelder-Mead from the best typical gains.
            with contextlib.suppress(BudgetExhausted):
                nelder_mead(problem, problem.best_unit, step=0.1, xatol=1e-3, fatol=1e-7)
        return policy

    def info(self, problem: Problem) -> dict:
        info = {"options": dict(self.options), "timesteps": self.options["timesteps"],
                "algorithm": "PPO"}
        if self._validation:
            info["validation"] = dict(self._validation)
            info["clone_accuracy"] = self._clone_accuracy
        return info
