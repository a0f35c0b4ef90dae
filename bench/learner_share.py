"""Where a training step's CPU goes: the env (JSBSim world + mission) against the learner.

    python bench/learner_share.py [--algos sac tqc crossq sac-128 sac-tf1] [--steps 4000]

For each learner (``modpilot train --algo`` names, shipped settings: 256x256, train_freq 4,
one thread; or a SAC variant of ``VARIANTS``: width, replay ratio, batch size), trains ``--steps`` env steps after ``learning_starts`` and measures, with the
process's CPU clock (user + system: robust to other work on the cores), the CPU spent in
``env.step`` / ``env.reset`` and the rest (the learner: action sampling, replay buffer,
gradient steps). Prints env steps per CPU-second, the env's share, and what that share
allows by Amdahl's law: the most that K env processes (SubprocVecEnv) can gain,
``1 / ((1 - share) + share / K)``, with the learner's work per env step unchanged.
Runs in alternating rounds (``--rounds``) so a change of machine load touches every
learner alike; the median round is printed.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from statistics import median

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("JSBSIM_DEBUG", "0")

import gymnasium as gym  # noqa: E402


# SB3 SAC with one setting changed (the same names as bench/learning_speed.py's candidates)
VARIANTS = {
    "sac-64": {"policy_kwargs": {"net_arch": [64, 64]}},
    "sac-128": {"policy_kwargs": {"net_arch": [128, 128]}},
    "sac-tf1": {"train_freq": 1},
    "sac-tf8-gs2": {"train_freq": 8, "gradient_steps": 2},
    "sac-batch512": {"batch_size": 512},
}


class TimedEnv(gym.Wrapper):
    """Counts the CPU seconds spent inside the wrapped env's step and reset."""

    def __init__(self, env):
        super().__init__(env)
        self.cpu_s = 0.0

    def step(self, action):
        started = time.process_time()
        try:
            return self.env.step(action)
        finally:
            self.cpu_s += time.process_time() - started

    def reset(self, **kwargs):
        started = time.process_time()
        try:
            return self.env.reset(**kwargs)
        finally:
            self.cpu_s += time.process_time() - started


def measure(algo: str, mission: str, steps: int, seed: int) -> dict:
    import torch
    from stable_baselines3.common.monitor import Monitor

    from modpilot.training.algorithms import algorithm_class, constructor_kwargs
    from modpilot.training.config import TrainConfig
    from modpilot.training.env import MissionEnv

    torch.set_num_threads(1)
    d = TrainConfig()
    env = TimedEnv(MissionEnv(d.aircraft, [mission], reward="task"))
    kwargs = dict(learning_rate=d.learning_rate, buffer_size=50_000, learning_starts=d.learning_starts,
                  batch_size=d.batch_size, tau=d.tau, gamma=d.gamma, train_freq=d.train_freq,
                  gradient_steps=d.gradient_steps, policy_kwargs={"net_arch": list(d.net_arch)}, seed=seed,
                  device="cpu", verbose=0)
    if algo in ("crossq", "sbx-crossq"):
        kwargs.update(learning_rate=1e-3, train_freq=1)  # as its candidate in bench/learning_speed.py
    learner = algo
    if algo in VARIANTS:
        kwargs.update(VARIANTS[algo])
        learner = "sac"
    model = algorithm_class(learner)("MlpPolicy", Monitor(env), **constructor_kwargs(learner, kwargs))
    model.learn(total_timesteps=d.learning_starts + 200)  # warm-up: random steps, first updates, JIT (SBX)
    env.cpu_s = 0.0
    started = time.process_time()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    total = time.process_time() - started
    share = env.cpu_s / total
    return {"algo": algo, "steps_per_cpu_s": steps / total, "env_share": share}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--algos", nargs="+", default=["sac", "tqc", "crossq"],
                   help="learners: modpilot train --algo names (sbx-* need sbx-rl) or SAC variants "
                   f"{sorted(VARIANTS)} (default: %(default)s)")
    p.add_argument("--steps", type=int, default=4000, help="measured env steps per learner and round "
                   "(default: %(default)s)")
    p.add_argument("--rounds", type=int, default=2, help="alternating rounds (default: %(default)s)")
    p.add_argument("--mission", default="track-hold", help="mission (default: %(default)s)")
    args = p.parse_args()
    rounds = {a: [] for a in args.algos}
    for r in range(args.rounds):
        for algo in args.algos:
            rounds[algo].append(measure(algo, args.mission, args.steps, seed=r))
    base = median(x["steps_per_cpu_s"] for x in rounds[args.algos[0]])
    print(f"| learner | env steps per CPU-s | vs {args.algos[0]} | env share of CPU | most gain from 2 / 4 env processes |")
    print("|---|---|---|---|---|")
    for algo, xs in rounds.items():
        speed, share = median(x["steps_per_cpu_s"] for x in xs), median(x["env_share"] for x in xs)
        gain = [1.0 / ((1 - share) + share / k) for k in (2, 4)]
        print(f"| {algo} | {speed:.0f} | {speed / base:.2f}x | {share:.1%} | {gain[0]:.3f}x / {gain[1]:.3f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
