"""Start a PPO actor where a teacher policy is: behaviour cloning before reinforcement.

PPO from a random actor spends its first thousands of windows sweeping gains over decades
of a rough landscape. Started instead from the control engineer's answer (``schedule``:
static gains per road class and speed cell), it refines a policy that already adapts:
the actor chooses among the teacher's tuned gain sets (a categorical action), the teacher
drives training drives, the actor is fitted to the teacher's choices on the observations
it met (cross-entropy, Adam), and the observation normaliser is set to those
observations' statistics, so PPO's first rollout already acts like the teacher.

Why choices and not continuous gains: on the body-sensor problem the penalty about tuned
gains is rough (an observer mode above the Nyquist frequency aliases), so a continuous
actor that imitates the schedule to 0.015 of the unit box on its training windows still
scored 0.21 against the schedule's 0.045 on other drives (``--quick`` problem, seed 0).
Every choice is a tuned gain set; a wrong choice costs a neighbouring cell's gains.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["clone_into_actor", "nearest_choice", "teacher_dataset"]


def teacher_dataset(env: Any, teacher: Callable[[np.ndarray], np.ndarray],
                    seeds: Sequence[int], initial_gains: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Observations and the teacher's actions on the drives of ``seeds`` (``env`` an
    ``AdaptiveGain-v0``, driven by its ``run_policy``).

    Returns ``(observations (n, n_obs), actions (n, d))``, the teacher driving every
    window (so the observations are those its own gains produce).
    """
    observations, actions = [], []

    def recorded(observation: np.ndarray) -> np.ndarray:
        action = np.clip(np.asarray(teacher(observation), dtype=np.float32), -1.0, 1.0)
        observations.append(np.asarray(observation, dtype=np.float32))
        actions.append(action)
        return action

    for seed in seeds:
        env.run_policy(recorded, int(seed), initial_gains)
    return np.array(observations), np.array(actions)


def nearest_choice(actions: np.ndarray, choices: np.ndarray) -> np.ndarray:
    """Index of the row of ``choices`` nearest to each action, ``(n,)``."""
    distance = ((actions[:, None, :] - choices[None, :, :]) ** 2).sum(axis=-1)
    return np.argmin(distance, axis=1)


def clone_into_actor(model: Any, vec_normalize: Any, observations: np.ndarray,
                     labels: np.ndarray, epochs: int = 300, learning_rate: float = 3e-3,
                     smoothing: float = 0.1, seed: int = 0) -> float:
    """Fit the categorical actor of ``model`` (an SB3 PPO, discrete actions) to ``labels``.

    ``vec_normalize`` (or None) gets the observations' mean and variance first, so the
    actor sees the inputs it will see in training. Only the actor (its MLP and action
    head) is fitted, by cross-entropy with label ``smoothing`` (the cloned policy keeps
    that much probability on the other choices, which is PPO's exploration); the critic
    learns in PPO. Returns the share of windows whose most likely action is the label.
    """
    import torch

    if vec_normalize is not None and vec_normalize.norm_obs:
        rms = vec_normalize.obs_rms
        rms.mean = observations.mean(axis=0).astype(np.float64)
        rms.var = observations.var(axis=0).astype(np.float64)
        rms.count = float(len(observations))
        inputs = np.clip((observations - rms.mean) / np.sqrt(rms.var + vec_normalize.epsilon),
                         -vec_normalize.clip_obs, vec_normalize.clip_obs)
    else:
        inputs = observations
    policy = model.policy
    x = torch.as_tensor(inputs, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.long)
    parameters = [*policy.mlp_extractor.policy_net.parameters(),
                  *policy.action_net.parameters()]
    optimizer = torch.optim.Adam(parameters, lr=learning_rate)
    loss_function = torch.nn.CrossEntropyLoss(label_smoothing=float(smoothing))
    generator = torch.Generator().manual_seed(int(seed))
    batch = min(256, len(x))
    for _ in range(int(epochs)):
        order = torch.randperm(len(x), generator=generator)
        for start in range(0, len(x), batch):
            rows = order[start:start + batch]
            logits = policy.action_net(policy.mlp_extractor.forward_actor(x[rows]))
            loss = loss_function(logits, y[rows])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        logits = policy.action_net(policy.mlp_extractor.forward_actor(x))
        return float(torch.mean((torch.argmax(logits, dim=1) == y).float()))
