"""Experience per CPU-second: the world, the env and the learning loops against raw JSBSim, in one run.

    python bench/learning_throughput.py [--json] [--quick] [--learners all]

Measured on type 1 flying track-hold over the track-any family (one 0.2 s agent step = 24 JSBSim
frames), each as env steps per CPU-second (user + system of every process involved) and as a
share of the ceiling, raw JSBSim measured in the same run:

* ``raw JSBSim``: ``FGFDMExec.run()`` x 24 and the four controls set (the ceiling);
* ``World.step`` in manual and stabilised mode (the stabilised mode's loops inside JSBSim);
* ``World.step, stabilised, Python loops``: the same loops in Python at every frame (the reference,
  ``sitl.stabilised.fly_reference``: how the stabilised mode ran before its loops moved into JSBSim);
* ``MissionEnv.step`` in manual and stabilised mode (observation, geometry, reward, judge, link);
* the learning loops: SB3 PPO and SAC with the settings of ``LEARNERS`` (env + rollout + update),
  PPO with its envs in this process (1 worker) and in 2 workers (this process and one more), the two
  timed in alternating rounds; for those, env steps per wall-second too (what two workers buy on two
  cores);
* ``raw JSBSim, 2 processes at once``: the same raw steps in two processes together against one alone,
  in alternating rounds: what a second process buys on the machine with no learner at all (the
  ceiling of the 2-worker speedup; cores that share a physical core or a memory bus give less than 2).

The world and env rows alternate short timed chunks with raw JSBSim and report medians, so a change
of load on the machine hits both alike. ``--json`` prints the rows as JSON (for docs/performance.md).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("JSBSIM_DEBUG", "0")

import numpy as np  # noqa: E402

from bench.sim_speed import make_raw  # noqa: E402
from modpilot.sitl import Controls, World  # noqa: E402
from modpilot.sitl.stabilised import Stabiliser, fly_reference, load_gains  # noqa: E402

AIRCRAFT, MISSION, SCENARIO = "uav_type1", "track-hold", "track-any"
# learner rows: name -> (algo, settings). PPO: as modpilot trains it by default (64x64, 16 envs, rollouts of 4,096,
# batch 1,024, 5 epochs) and at RL Zoo's usual 256x256 / batch 256 / 10 epochs; SAC: as modpilot trains it (256x256,
# batch 256, train_freq 4), at one update per env step (the literature's default), and the cheapest measured
# (64x64, batch 128, one gradient step every 8 env steps).
LEARNERS = {
    "PPO 64x64, 16 envs, n_steps 256, batch 1024, 5 epochs (default)": ("ppo", dict(net_arch=[64, 64], envs=16)),
    "PPO 64x64, 16 envs, n_steps 256, batch 256, 10 epochs": ("ppo", dict(net_arch=[64, 64], envs=16,
                                                                          batch_size=256, n_epochs=10)),
    "PPO 256x256, 16 envs, n_steps 256, batch 256, 10 epochs": ("ppo", dict(net_arch=[256, 256], envs=16,
                                                                            batch_size=256, n_epochs=10)),
    "SAC 256x256, batch 256, 1 update / 4 steps (default)": ("sac", dict(net_arch=[256, 256], batch_size=256,
                                                                          train_freq=4)),
    "SAC 256x256, batch 256, 1 update / step": ("sac", dict(net_arch=[256, 256], batch_size=256, train_freq=1)),
    "SAC 64x64, batch 128, 1 update / 8 steps": ("sac", dict(net_arch=[64, 64], batch_size=128, train_freq=8)),
    # the same updates per transition as the row above, the env's steps batched: 4 envs, one update per 2 vector steps
    "SAC 64x64, batch 128, 4 envs, 1 update / 8 transitions": ("sac", dict(net_arch=[64, 64], batch_size=128,
                                                                             train_freq=2, envs=4)),
}
QUICK = ("PPO 64x64, 16 envs, n_steps 256, batch 1024, 5 epochs (default)", "SAC 64x64, batch 128, 1 update / 8 steps",
         "SAC 64x64, batch 128, 4 envs, 1 update / 8 transitions")


def _cpu() -> float:
    return time.process_time()


# ------------------------------------------------------------------ world and env steppers
def world_stepper(mode: str):
    world = World(AIRCRAFT, SCENARIO, flight_mode="manual" if mode == "reference" else mode)
    world.reset(seed=0)
    controls = Controls(0.1, -0.05, 0.0, world.trim.throttle_norm)
    if mode == "reference":
        loops, fdm, frames = Stabiliser(load_gains(AIRCRAFT), 1.0 / world.fdm.frame_rate_hz), world.fdm, 24

        def steps(n: int) -> None:
            for _ in range(n):
                fly_reference(fdm, loops, controls, frames)
                fdm.state()
                world.target.step(world.control_period_s)
        return steps
    step = world.step

    def steps(n: int) -> None:
        for _ in range(n):
            step(controls)
    return steps


def env_stepper(mode: str):
    from modpilot.training.registration import mission_env

    env = mission_env(MISSION, AIRCRAFT, scenario=SCENARIO, flight_mode=mode, reward="task")
    env.reset(seed=0)
    action = np.array([0.05, -0.02, 0.75, 0.0], dtype=np.float32)

    def steps(n: int) -> None:
        for _ in range(n):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
    return steps


def interleaved(raw, ours, chunk: int, rounds: int) -> tuple[float, float, float]:
    """(raw steps per CPU-s, ours, median ratio ours/raw) from alternating timed chunks."""
    raw_s, ours_s, ratios = [], [], []
    for _ in range(rounds):
        c = _cpu()
        raw(chunk, 24)
        r = (_cpu() - c) / chunk
        c = _cpu()
        ours(chunk)
        o = (_cpu() - c) / chunk
        raw_s.append(r)
        ours_s.append(o)
        ratios.append(r / o)
    return 1.0 / statistics.median(raw_s), 1.0 / statistics.median(ours_s), statistics.median(ratios)


def _raw_rate(steps: int) -> float:
    """Raw JSBSim agent steps per wall-second in this process (a pool worker's task)."""
    raw = make_raw(AIRCRAFT)
    raw(50, 24)
    wall = time.perf_counter()
    raw(steps, 24)
    return steps / (time.perf_counter() - wall)


def two_process_speedup(steps: int, rounds: int) -> float:
    """Median over alternating rounds of (two processes' raw steps per wall-second together) / (one's alone)."""
    import multiprocessing

    ratios = []
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_raw_rate, [10, 10])  # both started and warm outside the timing
        for _ in range(rounds):
            alone = pool.apply(_raw_rate, (steps,))
            ratios.append(sum(pool.map(_raw_rate, [steps, steps], chunksize=1)) / alone)
    return statistics.median(ratios)


# ------------------------------------------------------------------ learning loops
def _ppo_model(settings: dict, workers: int, run: Path):
    from modpilot.training.config import PpoSettings, TrainConfig
    from modpilot.training.ppo import make_envs, new_model

    ppo = PpoSettings(**{k: settings[k] for k in ("batch_size", "n_epochs", "n_steps") if k in settings})
    cfg = TrainConfig(algo="ppo", aircraft=AIRCRAFT, missions=[MISSION], scenario=SCENARIO, flight_mode="stabilised",
                      reward="task", curriculum=False, net_arch=settings["net_arch"], envs=settings["envs"],
                      workers=workers, ppo=ppo, run_dir=str(run))
    cfg.validate()
    envs = make_envs(cfg)
    return new_model(cfg, envs, run), envs, cfg.ppo.n_steps * cfg.envs


def _sac_model(settings: dict):
    from stable_baselines3 import SAC
    from stable_baselines3.common.monitor import Monitor

    from modpilot.training.registration import mission_env

    from modpilot.training.vector import make_vec_env

    def one(index: int = 0):
        return Monitor(mission_env(MISSION, AIRCRAFT, scenario=SCENARIO, flight_mode="stabilised", reward="task"))

    env = make_vec_env(one, settings["envs"]) if settings.get("envs", 1) > 1 else one()
    model = SAC("MlpPolicy", env, batch_size=settings["batch_size"], train_freq=settings["train_freq"],
                gradient_steps=1, learning_starts=0, buffer_size=100_000,
                policy_kwargs={"net_arch": settings["net_arch"]}, seed=0, device="cpu")
    return model, env, 2_000


def _timed_learn(model, envs, steps: int) -> tuple[float, float]:
    """(CPU seconds of every process, wall seconds) of ``steps`` more env steps of learning."""
    from modpilot.training.ppo import worker_cpu_s

    cpu, workers_cpu, wall = _cpu(), worker_cpu_s(envs), time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return _cpu() - cpu + worker_cpu_s(envs) - workers_cpu, time.perf_counter() - wall


def learning_rows(name: str, steps: int, rounds: int) -> list[dict]:
    """Env steps per CPU-second (every process) and per wall-second of one learner's whole loop. PPO: with its
    envs in this process and in 2 workers, both built first and timed in alternating rounds (medians)."""
    import tempfile

    import torch

    torch.set_num_threads(1)
    algo, settings = LEARNERS[name]
    layouts = (1, 2) if algo == "ppo" else (1,)
    with tempfile.TemporaryDirectory() as tmp:
        runs = {}
        try:
            for workers in layouts:
                model, envs, warm = (_ppo_model(settings, workers, Path(tmp) / str(workers)) if algo == "ppo"
                                     else _sac_model(settings))
                runs[workers] = (model, envs)
                model.learn(warm)  # start-up (workers, the first rollout or buffer) outside the timing
            timings = {w: [] for w in layouts}
            for _ in range(rounds if algo == "ppo" else 1):
                for workers, (model, envs) in runs.items():
                    timings[workers].append(_timed_learn(model, envs, steps // (rounds if algo == "ppo" else 1)))
        finally:
            for _, envs in runs.values():
                envs.close()
    rows = []
    for workers, times in timings.items():
        n = steps // len(times)
        rows.append({"what": name + (f", {workers} worker{'s' if workers > 1 else ''}" if algo == "ppo" else ""),
                     "steps": steps, "workers": workers,
                     "steps_per_cpu_s": statistics.median(n / cpu for cpu, _ in times),
                     "steps_per_wall_s": statistics.median(n / wall for _, wall in times)})
    if algo == "ppo":
        rows[-1]["wall_speedup"] = rows[-1]["steps_per_wall_s"] / rows[0]["steps_per_wall_s"]
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--chunk", type=int, default=300, help="agent steps per timed chunk (default: %(default)s)")
    p.add_argument("--rounds", type=int, default=15, help="alternating rounds per row (default: %(default)s)")
    p.add_argument("--learn-steps", type=int, default=32_768,
                   help="env steps timed per learning row (default: %(default)s)")
    p.add_argument("--learn-rounds", type=int, default=4,
                   help="PPO: alternating rounds of the 1- and 2-worker layouts (default: %(default)s)")
    p.add_argument("--learners", choices=("quick", "all"), default="quick",
                   help="quick: the chosen PPO and SAC settings; all: every row of LEARNERS (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="fewer rounds and steps: a smoke run")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = p.parse_args()
    if args.quick:
        args.chunk, args.rounds, args.learn_steps, args.learn_rounds = 100, 3, 8192, 2
    raw = make_raw(AIRCRAFT)
    rows = []
    ceiling = None
    for what, make in (("World.step, manual", lambda: world_stepper("manual")),
                       ("World.step, stabilised", lambda: world_stepper("stabilised")),
                       ("World.step, stabilised, Python loops (before)", lambda: world_stepper("reference")),
                       ("MissionEnv.step, manual", lambda: env_stepper("manual")),
                       ("MissionEnv.step, stabilised", lambda: env_stepper("stabilised"))):
        raw_rate, rate, ratio = interleaved(raw, make(), args.chunk, args.rounds)
        ceiling = raw_rate if ceiling is None else statistics.median([ceiling, raw_rate])
        rows.append({"what": what, "steps_per_cpu_s": rate, "share_of_raw": ratio})
        print(f"  {what}: {rate:,.0f} steps/CPU-s, {ratio:.2f} of raw", file=sys.stderr, flush=True)
    rows.insert(0, {"what": "raw JSBSim, 24 frames + 4 controls", "steps_per_cpu_s": ceiling, "share_of_raw": 1.0})
    pair = two_process_speedup(args.chunk * 4, args.rounds // 2 + 1)
    rows.insert(1, {"what": "raw JSBSim, 2 processes at once", "wall_speedup": pair})
    print(f"  raw JSBSim, 2 processes at once: {pair:.2f}x one alone in steps/wall-s", file=sys.stderr, flush=True)
    names = list(LEARNERS) if args.learners == "all" else list(QUICK)
    for name in names:
        # SAC's update per env step is the cost: a quarter of the steps measures it as well
        steps = args.learn_steps if LEARNERS[name][0] == "ppo" else max(1024, args.learn_steps // 4)
        for row in learning_rows(name, steps, args.learn_rounds):
            row["share_of_raw"] = row["steps_per_cpu_s"] / ceiling
            rows.append(row)
            speedup = f" ({row['wall_speedup']:.2f}x one worker)" if "wall_speedup" in row else ""
            print(f"  {row['what']}: {row['steps_per_cpu_s']:,.0f} steps/CPU-s ({row['share_of_raw']:.2f} of raw), "
                  f"{row['steps_per_wall_s']:,.0f} steps/wall-s{speedup}", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps({"aircraft": AIRCRAFT, "mission": MISSION, "scenario": SCENARIO, "cores": os.cpu_count(),
                          "rows": rows}, indent=2))
        return 0
    print(f"{AIRCRAFT}, {MISSION} over {SCENARIO}; {os.cpu_count()} cores; CPU = user + system of every process")
    print(f"{'what':<78} {'steps/CPU-s':>12} {'of raw':>7} {'steps/wall-s':>13} {'x 1 worker':>10}")
    for row in rows:
        wall = f"{row['steps_per_wall_s']:>13,.0f}" if "steps_per_wall_s" in row else f"{'':>13}"
        speedup = f"{row['wall_speedup']:>10.2f}" if "wall_speedup" in row else f"{'':>10}"
        cpu = f"{row['steps_per_cpu_s']:>12,.0f} {row['share_of_raw']:>7.2f}" if "steps_per_cpu_s" in row else " " * 20
        print(f"{row['what']:<78} {cpu} {wall} {speedup}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
