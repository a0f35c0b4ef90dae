"""Learning from a teacher module first: its flights in the replay buffer, its actions cloned.

``modpilot train --imitate modules/baseline/pursuit-track`` flies the teacher (any pilot:
the classical guidance law, another trained module) on ``demo_episodes`` flights of the
run's own env -- same missions, scenario family and reward -- and before SAC starts:

1. puts every transition into SAC's replay buffer (the off-policy learner then sees,
   from its first update, what flying the task looks like and what it scores);
2. trains the actor by behaviour cloning: the negative log-likelihood of the teacher's
   actions under the actor's squashed Gaussian, which fits its mean *and* its spread
   (a mean-only fit would leave SAC's initial standard deviation of ~1, and its first
   stochastic flights would crash);
3. warms the critics up on those transitions with the actor held still, so that the
   first actor updates follow a critic that has seen the task, not a random one.

SAC then improves on the teacher with the run's reward. The entropy coefficient should
start low (``--ent-coef auto_0.05``): SAC's default of 1 pays the cloned actor for
spreading out again.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
import torch

from modpilot.companion.policy import load_pilot

SQUASH_EDGE = 0.999  # demo actions at the box's edge: atanh(+-1) is infinite


@dataclass
class Demonstrations:
    observations: np.ndarray
    actions: np.ndarray  # in the env's action box
    rewards: np.ndarray
    next_observations: np.ndarray
    dones: np.ndarray
    successes: int
    episodes: int


def collect(teacher_folder: str, make_env, episodes: int, seed: int) -> Demonstrations:
    """Fly the teacher ``episodes`` times in fresh envs from ``make_env()`` (seeds ``seed + i``)."""
    teacher = load_pilot(teacher_folder)
    obs_l, act_l, rew_l, next_l, done_l = [], [], [], [], []
    successes = 0
    for i in range(episodes):
        env = make_env()
        obs, _ = env.reset(seed=seed + i)
        teacher.reset(trim_throttle=env.world.trim.throttle_norm if env.world.trim else None)
        while True:
            action = np.asarray(teacher.act(obs), dtype=np.float32)
            next_obs, reward, terminated, truncated, info = env.step(action)
            obs_l.append(obs)
            act_l.append(action)
            rew_l.append(reward)
            next_l.append(next_obs)
            done_l.append(terminated)  # a timeout is a truncation: bootstrapped, as SB3 does
            obs = next_obs
            if terminated or truncated:
                successes += bool(info.get("success"))
                break
        env.close()
    return Demonstrations(np.array(obs_l), np.array(act_l), np.array(rew_l, dtype=np.float32),
                          np.array(next_l), np.array(done_l), successes, episodes)


def fill_buffer(model, demos: Demonstrations) -> None:
    """The teacher's transitions into SAC's replay buffer (actions scaled to [-1, 1], as SB3 stores them)."""
    scaled = model.policy.scale_action(demos.actions)
    for i in range(len(demos.actions)):
        model.replay_buffer.add(demos.observations[i:i + 1], demos.next_observations[i:i + 1], scaled[i:i + 1],
                                demos.rewards[i:i + 1], demos.dones[i:i + 1],
                                [{"TimeLimit.truncated": False}])


def clone(model, demos: Demonstrations, epochs: int = 30, batch_size: int = 256, lr: float = 1e-3,
          seed: int = 0) -> float:
    """Behaviour cloning of the actor: NLL of the teacher's (scaled) actions. Returns the last epoch's loss."""
    actor = model.actor
    obs = torch.as_tensor(demos.observations, dtype=torch.float32)
    target = torch.as_tensor(np.clip(model.policy.scale_action(demos.actions), -SQUASH_EDGE, SQUASH_EDGE),
                             dtype=torch.float32)
    optimiser = torch.optim.Adam(actor.parameters(), lr=lr)
    generator = torch.Generator().manual_seed(seed)
    loss_value = float("nan")
    actor.train()
    for _ in range(epochs):
        order = torch.randperm(len(obs), generator=generator)
        total, batches = 0.0, 0
        for start in range(0, len(obs), batch_size):
            idx = order[start:start + batch_size]
            mean, log_std, _ = actor.get_action_dist_params(obs[idx])
            dist = actor.action_dist.proba_distribution(mean, log_std)
            loss = -dist.log_prob(target[idx]).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, batches = total + loss.item(), batches + 1
        loss_value = total / max(1, batches)
    return loss_value


def warm_critics(model, gradient_steps: int) -> None:
    """SAC updates with the actor and the entropy coefficient held still: the critics learn the demos."""
    groups = [model.actor.optimizer] + ([model.ent_coef_optimizer] if model.ent_coef_optimizer else [])
    saved = [[g["lr"] for g in opt.param_groups] for opt in groups]
    for opt in groups:
        for g in opt.param_groups:
            g["lr"] = 0.0
    from stable_baselines3.common.logger import Logger

    model._update_learning_rate = lambda *_: None  # keep SB3 from restoring the schedule's rate
    model.set_logger(Logger(folder=None, output_formats=[]))  # learn() sets the run's own logger later
    try:
        model.train(gradient_steps=gradient_steps, batch_size=model.batch_size)
    finally:
        del model._update_learning_rate
        model._custom_logger = False
        for opt, rates in zip(groups, saved):
            for g, rate in zip(opt.param_groups, rates):
                g["lr"] = rate


def imitate(model, teacher_folder: str, make_env, episodes: int, seed: int, critic_steps: int = 5000) -> dict:
    """Collect, fill, clone, warm up; returns what was done (for the run's config and card)."""
    started, started_cpu = time.perf_counter(), time.process_time()
    demos = collect(teacher_folder, make_env, episodes, seed)
    print(f"imitation: {episodes} teacher flights ({demos.successes} successes), {len(demos.actions)} transitions",
          file=sys.stderr, flush=True)
    fill_buffer(model, demos)
    loss = clone(model, demos, seed=seed)
    warm_critics(model, critic_steps)
    return {"teacher": str(teacher_folder), "episodes": episodes, "teacher_successes": demos.successes,
            "transitions": int(len(demos.actions)), "bc_nll": round(loss, 4), "critic_steps": critic_steps,
            "seconds": round(time.perf_counter() - started, 1),
            "cpu_seconds": round(time.process_time() - started_cpu, 1)}
