"""Learning per wall-clock minute on Mission 2 for a few SAC settings (docs/training.md).

    python bench/learning_speed.py --minutes 8 --out ~/modpilot-runs/speed

Runs each setting for the same wall-clock budget, two at a time (one torch thread each,
the two cores of this machine), then prints, per setting: env steps/s, episodes, and the
condition-based success rate and mean score of the last 20 training episodes.
"""
from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SETTINGS = {
    "256x256 tf1": dict(net_arch=[256, 256], train_freq=1, gradient_steps=1),
    "256x256 tf4": dict(net_arch=[256, 256], train_freq=4, gradient_steps=1),
    "128x128 tf1": dict(net_arch=[128, 128], train_freq=1, gradient_steps=1),
    "256x256 tf8 gs2": dict(net_arch=[256, 256], train_freq=8, gradient_steps=2),
}


def _run(args):
    name, overrides, minutes, out, seed = args
    from training.train import TrainConfig, train

    folder = Path(out) / name.replace(" ", "_")
    cfg = TrainConfig(aircraft="uav_type1", missions=["track"], run_dir=str(folder), seed=seed,
                      env_steps=10**9, wall_minutes=minutes, checkpoint_every=10**9, **overrides)
    train(cfg, command=f"bench/learning_speed.py {name}", progress_bar=False)
    return name, folder


def summarise(folder: Path) -> dict:
    rows = list(csv.DictReader((folder / "episodes.csv").open()))
    last = rows[-20:]
    steps = int(rows[-1]["env_steps"]) if rows else 0
    wall = float(rows[-1]["wall_s"]) if rows else 1.0
    return {"episodes": len(rows), "env_steps": steps, "steps_per_s": steps / wall,
            "success_last20": sum(r["success"] == "True" for r in last) / max(1, len(last)),
            "score_last20": sum(float(r["score"]) for r in last) / max(1, len(last))}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--minutes", type=float, default=8.0)
    p.add_argument("--out", default="~/modpilot-runs/speed")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--only", nargs="*", help="a subset of the settings")
    a = p.parse_args()
    out = Path(a.out).expanduser()
    names = a.only or list(SETTINGS)
    with mp.get_context("spawn").Pool(2) as pool:
        results = pool.map(_run, [(n, SETTINGS[n], a.minutes, out, a.seed) for n in names])
    print(f"Mission 2, uav_type1, {a.minutes} min wall clock each, two runs at a time")
    print("| setting | env steps/s | episodes | success (last 20) | mean score (last 20) |")
    print("|---|---|---|---|---|")
    for name, folder in results:
        s = summarise(folder)
        print(f"| {name} | {s['steps_per_s']:.0f} | {s['episodes']} | {s['success_last20']:.0%} | "
              f"{s['score_last20']:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
