"""One decision's inference: a shipped module's ``actor.pt`` (plain torch, what the companion
flies) against SB3's SAC actor carrying the same weights, in the same process (docs/performance.md).

    python bench/policy_inference.py [--module modules/paper/module1] [--calls 3000]

Both run on one torch thread on the same observations; the script checks that their actions
are identical and prints the median time per call of each, and their ratio.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def timed(act, observations, calls: int) -> float:
    for obs in observations[:200]:  # warm up
        act(obs)
    samples = []
    for i in range(calls):
        t = time.perf_counter()
        act(observations[i % len(observations)])
        samples.append(time.perf_counter() - t)
    return statistics.median(samples) * 1000.0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--module", default="modules/paper/module1")
    p.add_argument("--calls", type=int, default=3000)
    a = p.parse_args()
    import torch
    from stable_baselines3 import SAC

    from modpilot.companion.policy import Policy
    from modpilot.training.env import MissionEnv

    torch.set_num_threads(1)
    policy = Policy(a.module)  # actor.pt
    data = torch.load(Path(a.module) / "actor.pt", weights_only=True)
    env = MissionEnv(policy.contract.aircraft, policy.contract.missions)
    sb3 = SAC("MlpPolicy", env, policy_kwargs={"net_arch": data["net_arch"]}, device="cpu", learning_starts=10**9)
    missing = sb3.actor.load_state_dict(data["state_dict"], strict=False)
    assert not missing.unexpected_keys and all(k.startswith("log_std") for k in missing.missing_keys), missing
    sb3.actor.eval()

    def sb3_act(obs):  # what companion.policy did before actor.pt: SB3's actor, deterministic
        with torch.no_grad():
            squashed = sb3.actor(torch.as_tensor(obs).unsqueeze(0), deterministic=True)
        return sb3.policy.unscale_action(squashed.numpy()[0])

    observations = list(np.random.default_rng(0).uniform(-1, 1, (500, 100)).astype(np.float32))
    diff = max(float(np.abs(policy.act(o) - sb3_act(o)).max()) for o in observations[:50])
    plain, through_sb3 = timed(policy.act, observations, a.calls), timed(sb3_act, observations, a.calls)
    print(f"{a.module}: actor.pt {plain:.3f} ms, SB3 actor {through_sb3:.3f} ms per decision (median of "
          f"{a.calls}); SB3 / actor.pt = {through_sb3 / plain:.2f}; largest action difference {diff:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
