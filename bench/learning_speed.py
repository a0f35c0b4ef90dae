"""Learning per CPU-minute: candidate learners side by side on the tracking family (docs/training.md).

    python bench/learning_speed.py --candidates sac sac-128 imitate --seeds 0 1 2 --cap-minutes 60 \
        --out ~/modpilot-runs/learning-speed

    python bench/learning_speed.py --candidates dagger dagger-stabilised bc --mission approach-hold \
        --out ~/modpilot-runs/learning-speed-approach

Each candidate is a ``modpilot train`` configuration (the ``CANDIDATES`` table: SAC settings,
learning from the guidance baseline first, learned modules taught by DAgger, ...). Every
(candidate, seed) trains on the sustained-tracking mission (``track-hold`` over ``track-any``;
``--mission approach-hold``: the approach family, ``approach-any``; reward ``task``) with a
deterministic evaluation on 50 fixed seeds every ``--eval-every`` env steps
(``training.eval_callback``), stops at 90 % success or at the CPU-minute cap, and is run as its own
process, ``--parallel`` at a time (one torch thread each: two cores).

Printed per candidate, from the runs' ``evaluations.csv``: **CPU-minutes until the
evaluation first reaches 90 %** -- the run process's own CPU time (user + system), which other
work on the cores does not inflate (older runs: wall x processes); median and range over the
seeds, "> cap" for a run that never did --, the best evaluation, env steps per CPU-second
and peak memory, and the ratio of
the median CPU-minutes against the baseline candidate (``sac``: SB3 SAC as shipped) measured
in the same invocation. A learning-curve plot over CPU-minutes goes to ``OUT/curves.png``.
Runs that finished are reused (their folder holds ``done.json``): rerun with more seeds or
candidates and only the missing runs train.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from statistics import median

ROOT = Path(__file__).resolve().parents[1]
TARGET_SUCCESS = 0.9
BASE = ["--reward", "task", "--no-progress"]
# candidate -> extra `modpilot train` flags (SB3 SAC 256x256, train_freq 4 is the shipped default)
CANDIDATES = {
    "sac": [],
    "sac-128": ["--net-arch", "128", "128"],
    "sac-64": ["--net-arch", "64", "64"],
    "sac-tf1": ["--train-freq", "1"],
    "sac-tf8-gs2": ["--train-freq", "8", "--gradient-steps", "2"],
    "sac-batch512": ["--batch-size", "512"],
    "imitate": ["--imitate", "modules/baseline/pursuit-{kind}", "--ent-coef", "auto_0.05"],
    "residual": ["--residual-over", "modules/baseline/pursuit-{kind}"],
    "tqc": ["--algo", "tqc"],
    "crossq": ["--algo", "crossq", "--learning-rate", "0.001", "--train-freq", "1"],
    # SBX (JAX): needs `pip install sbx-rl` in the interpreter that runs this bench
    "sbx-sac": ["--algo", "sbx-sac"],
    "sbx-crossq": ["--algo", "sbx-crossq", "--learning-rate", "0.001", "--train-freq", "1"],
    # learned modules (training.dagger): a network over estimated features, the guidance law labelling
    "dagger-ego1": ["--algo", "dagger", "--features", "ego-v1", "--sensor-mix"],
    "dagger": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix"],
    "dagger-perfect": ["--algo", "dagger", "--features", "ego-v2"],  # perfect telemetry in training
    "dagger-128": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--net-arch", "128", "128"],
    "dagger-512": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--net-arch", "512", "512"],
    "dagger-beta0": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--dagger-beta", "0"],
    # the approach's levers: 40 flights an iteration (coverage of the 360 deg family), the target's frame
    "dagger-e40": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised",
                   "--dagger-episodes", "40"],
    "dagger-e40-ego3": ["--algo", "dagger", "--features", "ego-v3", "--sensor-mix", "--flight-mode", "stabilised",
                        "--dagger-episodes", "40"],
    # behaviour cloning with the same features: the teacher flies every flight (beta 1), no on-policy data
    "bc": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--dagger-beta", "1"],
    # the network asks for attitude; the vehicle's inner loops fly it (the law in the same mode teaches)
    "dagger-stabilised": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised"],
    "bc-stabilised": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised",
                      "--dagger-beta", "1"],
    # reinforcement learning on top of DAgger (training.dagger_sac): critics of the task reward, TD3+BC's actor loss
    "dagger-sac": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised",
                   "--dagger-mirror", "--sac-weight", "1.0"],
    "dagger-sac-0.25": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised",
                        "--dagger-mirror", "--sac-weight", "0.25"],
    # Jump-Start RL's guide: the teacher flies the first U(0, H) s of each student flight, H from 30 s, halved as it holds
    "dagger-jsrl": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised",
                    "--dagger-mirror", "--jump-start", "30"],
    # the decision period: the network decides every 5 agent steps (1 s) and holds its action
    "dagger-repeat5": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised",
                       "--dagger-mirror", "--action-repeat", "5"],
    # a curriculum over the family's ranges: training flights from the gentlest quarter of each difficulty range,
    # a quarter more each time an evaluation holds (training.range_curriculum)
    "dagger-curriculum": ["--algo", "dagger", "--features", "ego-v2", "--sensor-mix", "--flight-mode", "stabilised",
                          "--dagger-mirror", "--range-curriculum", "0.25"],
}
# Named in the learners' comparison and not run here (docs/training.md says why): 2 env processes (SubprocVecEnv).
# One thread per run, for torch and for XLA (JAX) alike.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}


INTERRUPTED_EXIT = 130  # `modpilot train` stopped by Ctrl-C (modpilot.progress.INTERRUPTED_EXIT)


class RunInterrupted(Exception):
    """A run stopped by Ctrl-C: its checkpoint stands and no done.json is written (the same command resumes it)."""


RUNNING: set = set()  # the `modpilot train` processes in flight: Ctrl-C passes to them (each checkpoints and stops)


def _run(candidate: str, seed: int, out: Path, cap_minutes: float, eval_every: int, eval_episodes: int,
         mission: str = "track-hold") -> dict:
    run = out / f"{candidate}-s{seed}"
    done = run / "done.json"
    if done.exists():
        return json.loads(done.read_text())
    kind = mission.removesuffix("-hold")
    flags = [f.format(kind=kind) for f in CANDIDATES[candidate]] + ["--mission", mission]
    # track-hold trains a residual over the guidance law by default (the winner): the others from scratch
    learner = [] if "--residual-over" in flags else ["--from-scratch"]
    cmd = [sys.executable, "-m", "modpilot.cli", "train", *BASE, *learner, *flags, "--seed", str(seed),
           "--run-dir", str(run), "--env-steps", "100000000", "--cpu-minutes", str(cap_minutes),
           "--eval-every", str(eval_every), "--eval-episodes", str(eval_episodes), "--stop-at", str(TARGET_SUCCESS)]
    started = time.perf_counter()
    with open(out / f"{candidate}-s{seed}.log", "w") as log:
        process = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                   env={**os.environ, **THREAD_ENV})
        RUNNING.add(process)
        _, status, usage = os.wait4(process.pid, 0)
        RUNNING.discard(process)
    if os.waitstatus_to_exitcode(status) in (INTERRUPTED_EXIT, -signal.SIGINT):  # Ctrl-C: not done, resumable
        raise RunInterrupted(run)
    result = {"candidate": candidate, "seed": seed, "exit": os.waitstatus_to_exitcode(status),
              "wall_s": round(time.perf_counter() - started, 1), "peak_rss_mb": round(usage.ru_maxrss / 1024, 1),
              **_summary(run)}
    done.write_text(json.dumps(result, indent=2))
    return result


def _summary(run: Path) -> dict:
    evaluations = list(csv.DictReader((run / "evaluations.csv").open())) if (run / "evaluations.csv").exists() else []
    # the CPU time the run's process used where recorded; older runs: wall x processes (an upper bound)
    key = "process_cpu_minutes" if evaluations and evaluations[0].get("process_cpu_minutes") else "cpu_minutes"
    reached = next((float(r[key]) for r in evaluations if float(r["success"]) >= TARGET_SUCCESS), None)
    # SB3 runs: checkpoint/progress.json; DAgger runs (training.dagger): checkpoint/state.json
    saved = [run / "checkpoint" / name for name in ("progress.json", "state.json")]
    progress = next((json.loads(p.read_text()) for p in saved if p.exists()), {"env_steps": 0, "wall_s": 1.0})
    return {"cpu_minutes_to_target": reached,
            "best_success": max((float(r["success"]) for r in evaluations), default=None),
            "env_steps": progress["env_steps"], "env_steps_per_s": round(progress["env_steps"] / progress["wall_s"], 1),
            # per second of the process's CPU (the evaluations' flights included) where recorded
            "env_steps_per_cpu_s": round(progress["env_steps"] / progress["cpu_s"], 1) if progress.get("cpu_s") else None,
            "cpu_measure": "process" if key == "process_cpu_minutes" else "wall x processes",
            "curve": [(float(r[key]), float(r["success"])) for r in evaluations],
            "crash_curve": [(float(r[key]), int(r["crash"]) / int(r["episodes"])) for r in evaluations]}


def _adopted(spec: str) -> dict:
    """CANDIDATE:SEED:RUN_DIR -> that run's result, as if the bench had run it (no peak memory known)."""
    try:
        candidate, seed, run = spec.split(":", 2)
        seed = int(seed)
    except ValueError:
        raise SystemExit(f"--adopt {spec!r}: expected CANDIDATE:SEED:RUN_DIR") from None
    if candidate not in CANDIDATES:
        raise SystemExit(f"--adopt {spec!r}: unknown candidate {candidate!r}; expected one of {sorted(CANDIDATES)}")
    run_dir = Path(run).expanduser()
    if not (run_dir / "evaluations.csv").is_file():
        raise SystemExit(f"--adopt {spec!r}: {run_dir} has no evaluations.csv (a run with --eval-every)")
    summary = _summary(run_dir)
    done = json.loads((run_dir / "done.json").read_text()) if (run_dir / "done.json").is_file() else {}
    return {"candidate": candidate, "seed": seed, "exit": 0, "wall_s": done.get("wall_s"),
            "peak_rss_mb": done.get("peak_rss_mb"), "adopted": str(run_dir), **summary}


def _table(results: list[dict], cap: float) -> str:
    by = {}
    for r in results:
        by.setdefault(r["candidate"], []).append(r)
    base_runs = by.get("sac", [])
    base = _median_minutes(base_runs, cap)
    base_reached = bool(base_runs) and sum(r["cpu_minutes_to_target"] is not None for r in base_runs) * 2 > len(base_runs)
    lines = ["| candidate | seeds | CPU-min to 90 % (median; per seed) | vs sac | best eval | env steps per CPU-s | peak MB |",
             "|---|---|---|---|---|---|---|"]
    for name, runs in by.items():
        minutes = [r["cpu_minutes_to_target"] for r in runs]
        # a run that never reached the target: "> the CPU-minutes of its last evaluation"
        shown = ", ".join(f"{m:.1f}" if m is not None else
                          f"> {min(cap, r['curve'][-1][0]) if r['curve'] else cap:g}" for m, r in zip(minutes, runs))
        reached = sum(m is not None for m in minutes) * 2 > len(minutes)  # the median run reached it
        med = _median_minutes(runs, cap)
        shown_median = f"{med:.1f}" if reached else f"never (> {cap:g} cap)"
        if not reached or not base:
            ratio = "–" if name != "sac" else "1"
        else:  # against a baseline that never reached the target, the ratio is a lower bound
            ratio = f"{base / med:.1f}x" if base_reached else f">= {base / med:.0f}x"
        best = max((r["best_success"] or 0.0) for r in runs)
        # a run stopped at its first evaluation (a step or two) has no training speed to show
        steps = [r["env_steps_per_cpu_s"] or r["env_steps_per_s"] for r in runs if r["env_steps"] >= 100]
        # † an older run measured in wall x processes (an upper bound on its CPU time)
        mark = " †" if any(r.get("cpu_measure", "process") != "process" for r in runs) else ""
        lines.append(f"| {name}{mark} | {len(runs)} | {shown_median} ({shown}) | {ratio} | {best:.0%} | "
                     f"{f'{median(steps):.0f}' if steps else '– (no training step)'} | "
                     f"{max((r['peak_rss_mb'] or 0) for r in runs) or '–'} |")
    if any(r.get("cpu_measure", "process") != "process" for r in results):
        lines.append("\n† measured as wall x processes (a run from before process CPU time was recorded): "
                     "an upper bound on its CPU time")
    return "\n".join(lines)


def _median_minutes(runs: list[dict], cap: float) -> float | None:
    if not runs:
        return None
    return median(r["cpu_minutes_to_target"] if r["cpu_minutes_to_target"] is not None else cap for r in runs)


def _plot(results: list[dict], path: Path, mission: str = "track-hold") -> None:
    """Success (the measure) and the share of evaluation flights ending in the ground (what a
    learner from scratch learns first) over CPU-minutes, one line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_crash) = plt.subplots(1, 2, figsize=(12, 4.5), sharex=True)
    colours = {}
    for r in results:
        colour = colours.setdefault(r["candidate"], f"C{len(colours)}")
        first = r["seed"] == min(q["seed"] for q in results if q["candidate"] == r["candidate"])
        label = r["candidate"] + (" †" if r.get("cpu_measure", "process") != "process" else "")
        for axis, key in ((ax, "curve"), (ax_crash, "crash_curve")):
            if r.get(key):
                x, y = zip(*r[key])
                axis.plot(x, y, color=colour, alpha=0.8, marker="o", markersize=3, label=label if first else None)
    ax.axhline(TARGET_SUCCESS, color="k", linestyle=":", linewidth=1)
    ax.set_ylabel(f"success, fixed evaluation seeds ({mission})")
    ax_crash.set_ylabel("share of those flights ending in the ground")
    for axis in (ax, ax_crash):
        axis.set_xlabel("CPU-minutes (the run's process, user + system; †: wall x processes)")
        axis.set_ylim(0, 1)
    ax.legend(fontsize=8, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--candidates", nargs="+", default=["sac", "imitate"], choices=sorted(CANDIDATES))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--cap-minutes", type=float, default=60.0, help="CPU-minute cap per run (its process's CPU "
                   "time, user + system; default: %(default)s)")
    p.add_argument("--eval-every", type=int, default=20_000, help="env steps (default: %(default)s)")
    p.add_argument("--eval-episodes", type=int, default=50)
    p.add_argument("--mission", default="track-hold", choices=("track-hold", "approach-hold"),
                   help="the family the candidates learn: tracking (track-any) or approach (approach-any); use "
                   "one --out per mission (default: %(default)s)")
    p.add_argument("--parallel", type=int, default=2, help="runs at a time (default: %(default)s, the cores)")
    p.add_argument("--out", default="~/modpilot-runs/learning-speed")
    p.add_argument("--adopt", nargs="+", default=[], metavar="CANDIDATE:SEED:RUN_DIR",
                   help="count a `modpilot train` run made elsewhere with the candidate's settings (same mission, "
                   "reward and evaluation seeds) as that candidate's seed: its evaluations.csv is read, nothing runs")
    args = p.parse_args()
    out = Path(args.out).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(c, s) for c in args.candidates for s in args.seeds]
    pool = ThreadPoolExecutor(max_workers=args.parallel)
    try:
        results = list(pool.map(lambda job: _run(job[0], job[1], out, args.cap_minutes, args.eval_every,
                                                 args.eval_episodes, args.mission), jobs))
    except (KeyboardInterrupt, RunInterrupted):  # the runs stop at their last whole checkpoint; the same command resumes them
        pool.shutdown(wait=False, cancel_futures=True)
        for process in list(RUNNING):
            process.send_signal(signal.SIGINT)
        for process in list(RUNNING):
            process.wait()
        print(f"interrupted: the runs in flight stopped at their last checkpoint in {out}; run the same command to "
              "resume them (finished runs are not run again)", file=sys.stderr)
        return 130
    pool.shutdown()
    results += [_adopted(spec) for spec in args.adopt]
    print(_table(results, args.cap_minutes))
    _plot(results, out / "curves.png", args.mission)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
