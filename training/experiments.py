"""The paper's Experiments 1-4 (Tables 5-8): run them at a profile, tabulate beside the paper.

``run_experiments(["2-1"], profile="smoke", out="~/modpilot-runs/experiments")`` runs 2-1
and, first, what it depends on (1-1), reusing any run already finished in ``out``.

Kinds of experiment (``training/experiments.toml``):

* ``train``: one ``modpilot train`` run (optionally initialised from another experiment's
  module); its table comes from the episodes CSV: min / max / mean score and cumulative
  successes, counted both as the paper does (score >= R_s) and by the success condition.
* ``connected`` (3-1): the trained modules flown in sequence, deterministically, on the
  combined mission for the profile's episode count -- no further training.
* ``test`` (4-1, 4-2): the same, on noisy starts with an altitude offset.

Each run of an experiment with one seed writes ``out/<id>/seed-<s>/result.json`` (and its
``run/``, ``scores.png``, trajectory plots); the plan writes ``out/results.md`` (our tables
beside the paper's; with several seeds, each figure as mean ± standard deviation),
``out/<id>/scores.png`` (the spread over seeds) and Figures 16 and 18.
``training.sweep`` runs the (experiment, seed) runs on worker processes or on Ray.

A profile may take an experiment's module instead of training it: ``shipped`` names a
shipped module (``modules/paper/module1``: a fresh clone has it; a ``train`` experiment
tabulates its training record, ``episodes.csv`` and ``module.json``, and the connected and
test experiments fly it), ``runs`` a finished ``modpilot train`` run on the local machine.
:func:`check_plan` checks that they are there, and trained with the seed asked for, before
anything runs.
"""
from __future__ import annotations

import json
import statistics
import sys
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from modpilot.companion.missions import load_mission
from modpilot.modules import MODULES_DIR

from .evaluate import DEFAULT_NOISE_SCALE, evaluate
from .plots import read_episodes, score_curves, score_spread, trajectory_3d
from .budget import PlainProgress
from .train import TrainConfig, run_training

PLAN_FILE = Path(__file__).resolve().parent / "experiments.toml"
PROJECT_DIR = MODULES_DIR.parent  # "modules/paper/module1" in the plan: the shipped modules, checkout or package
KINDS = ("train", "connected", "test")
TRAJECTORY_SEED = 424_242  # the start the Figure 16/18 plots fly from


class ExperimentError(ValueError):
    """An unknown experiment or profile, or a bad plan file."""


class RunInterrupted(Exception):
    """A run's training was stopped by a signal (Ctrl-C, a sweep stopping its workers): no result is
    written, and running the experiment again resumes it from its checkpoint."""


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


@dataclass
class Result:
    id: str
    seed: int
    what: str
    kind: str
    episodes: int
    min_score: float
    max_score: float
    mean_score: float
    score_successes: int
    condition_successes: int
    budget: str
    paper: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


def load_plan(path: str | Path = PLAN_FILE) -> dict:
    try:
        return tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ExperimentError(f"cannot read experiment plan {path}: {exc}") from exc


def _dependencies(spec: dict) -> list[str]:
    return ([spec["init_from"]] if spec.get("init_from") else []) + list(spec.get("modules", []))


def order(ids: list[str], plan: dict) -> list[str]:
    """``ids`` and everything they depend on, dependencies first."""
    experiments = plan["experiments"]
    done: list[str] = []

    def visit(i: str, path: tuple[str, ...] = ()) -> None:
        if i not in experiments:
            raise ExperimentError(f"unknown experiment {i!r}: expected one of {sorted(experiments)}")
        if i in path:
            raise ExperimentError(f"experiment dependencies loop: {' -> '.join(path + (i,))}")
        for dep in _dependencies(experiments[i]):
            visit(dep, path + (i,))
        if i not in done:
            done.append(i)

    for i in ids:
        visit(i)
    return done


def run_folder(out: Path, i: str, seed: int) -> Path:
    return Path(out) / i / f"seed-{seed}"


def training_run(out: Path, i: str, seed: int, prof: dict) -> Path:
    """The training run folder of experiment ``i``: its own, or one the profile adopts
    (``runs = { "1-1" = "~/modpilot-runs/module1" }``: a run made by ``modpilot train``)."""
    adopted = prof.get("runs", {}).get(i)
    return Path(adopted).expanduser() if adopted else run_folder(out, i, seed) / "run"


def shipped_module(prof: dict, i: str) -> Path | None:
    """The shipped module a profile takes for experiment ``i`` (``shipped = { "1-1" =
    "modules/paper/module1" }``; relative paths are the project's), or None."""
    path = prof.get("shipped", {}).get(i)
    if not path:
        return None
    path = Path(path).expanduser()
    return path if path.is_absolute() else PROJECT_DIR / path


def module_folder(out: Path, i: str, seed: int, prof: dict) -> Path:
    """The module experiment ``i`` yields: a shipped one the profile names, else its training run's."""
    return shipped_module(prof, i) or training_run(out, i, seed, prof) / "module"


def _check_source(i: str, seed: int, profile: str, prof: dict, kind: str) -> None:
    """What a profile adopts for experiment ``i`` (a shipped module, a finished run) is there and
    was trained with ``seed``: else an :class:`ExperimentError` that says so, before anything runs."""
    shipped = shipped_module(prof, i)
    if shipped is not None:
        where = f"experiment {i}: profile {profile!r} takes the shipped module {prof['shipped'][i]}"
        contract = shipped / "module.json"
        if not contract.is_file():
            raise ExperimentError(f"{where}, which is not there (no {contract})")
        trained_seed = json.loads(contract.read_text()).get("seed")
        if trained_seed != seed:
            raise ExperimentError(f"{where}, trained with seed {trained_seed}; run this profile with "
                                  f"--seed {trained_seed} --seeds 1")
        if kind == "train" and not (shipped / "episodes.csv").is_file():
            raise ExperimentError(f"{where}, which holds no episodes.csv (its training record) to tabulate")
        return
    adopted = prof.get("runs", {}).get(i)
    if not adopted:
        return
    run = Path(adopted).expanduser()
    where = f"experiment {i}: profile {profile!r} adopts the training run {adopted}"
    if not run.is_dir():
        raise ExperimentError(f"{where}, which is not on the local machine (it is a run of the machine that trained "
                              "it, and its module is not shipped); run the experiment with another profile "
                              "(e.g. --profile short), or leave it out")
    try:
        trained_seed = json.loads((run / "config.json").read_text())["seed"]
    except (OSError, ValueError, KeyError) as exc:
        raise ExperimentError(f"{where}, which has no readable config.json ({exc})") from None
    if trained_seed != seed:
        raise ExperimentError(f"{where}, trained with seed {trained_seed}; run this profile with "
                              f"--seed {trained_seed} --seeds 1")
    if not (run / "module" / "module.json").is_file():
        raise ExperimentError(f"{where}, which has no module/ yet (finish its training)")


def check_plan(ids: list[str], seeds: list[int], profile: str, plan: dict) -> list[str]:
    """Everything ``ids`` (and their dependencies) need at ``profile`` is there: the profile, the
    experiments' kinds, what the profile adopts. Returns the ids in run order; raises
    :class:`ExperimentError` on the first problem, before any run starts (a configuration error
    is reported once, not retried by a sweep's workers)."""
    if profile not in plan.get("profiles", {}):
        raise ExperimentError(f"unknown profile {profile!r}: expected one of {sorted(plan.get('profiles', {}))}")
    prof, ordered = plan["profiles"][profile], order(ids, plan)
    for i in ordered:
        kind = plan["experiments"][i].get("kind")
        if kind not in KINDS:
            raise ExperimentError(f"experiment {i}: kind {kind!r}: expected one of {KINDS}")
        for seed in seeds:
            _check_source(i, seed, profile, prof, kind)
    return ordered


def run_dependencies(i: str, plan: dict) -> list[str]:
    return _dependencies(plan["experiments"][i])


def run_one(i: str, seed: int, profile: str, out: str | Path, plan: dict | None = None,
            progress: bool = False) -> Result:
    """One experiment with one seed (its dependencies' runs of the same seed must be done);
    reuses a finished run. Writes ``out/<i>/seed-<seed>/result.json``."""
    plan = plan or load_plan()
    if profile not in plan["profiles"]:
        raise ExperimentError(f"unknown profile {profile!r}: expected one of {sorted(plan['profiles'])}")
    if i not in plan["experiments"]:
        raise ExperimentError(f"unknown experiment {i!r}: expected one of {sorted(plan['experiments'])}")
    prof, spec = plan["profiles"][profile], plan["experiments"][i]
    out = Path(out).expanduser()
    folder = run_folder(out, i, seed)
    done = folder / "result.json"
    if done.exists():  # finished before: reuse it (a sweep resumes without redoing)
        return Result(**json.loads(done.read_text()))
    _check_source(i, seed, profile, prof, spec["kind"])
    folder.mkdir(parents=True, exist_ok=True)
    if spec["kind"] == "train":
        result = _train(i, spec, prof, folder, out, seed, progress)
    elif spec["kind"] in ("connected", "test"):
        result = _fly(i, spec, prof, folder, out, seed)
    else:
        raise ExperimentError(f"experiment {i}: kind {spec['kind']!r}: expected one of {KINDS}")
    tmp = done.with_suffix(".tmp")
    tmp.write_text(json.dumps(asdict(result), indent=2))
    tmp.replace(done)
    return result


def run_experiments(ids: list[str], profile: str = "smoke", out: str | Path = "~/modpilot-runs/experiments",
                    plan: dict | None = None, seed: int = 0, progress: bool = True) -> list[Result]:
    """Run ``ids`` (and their dependencies) with one seed, in this process, and tabulate."""
    plan = plan or load_plan()
    ordered = check_plan(ids, [seed], profile, plan)
    out = Path(out).expanduser()
    results = [run_one(i, seed, profile, out, plan, progress) for i in ordered]
    write_report(results, out, profile, plan["profiles"][profile])
    return results


def _train(i, spec, prof, folder: Path, out: Path, seed: int, progress: bool) -> Result:
    shipped = shipped_module(prof, i)
    if shipped is not None:  # a shipped module: tabulate its training record (episodes.csv, module.json)
        run = module = shipped
        adopted = f"shipped module {prof['shipped'][i]}: "
    elif prof.get("runs", {}).get(i):  # adopted (checked by _check_source): tabulate that run as it stands
        run = training_run(out, i, seed, prof)
        module, adopted = run / "module", "adopted run " + str(run) + ": "
    else:
        run, adopted = training_run(out, i, seed, prof), ""
        knobs = {k: prof[k] for k in ("net_arch", "learning_starts", "buffer_size", "batch_size",
                                      "checkpoint_every") if k in prof}
        cfg = TrainConfig(aircraft=spec["aircraft"], missions=list(spec["missions"]), run_dir=str(run),
                          seed=seed, env_steps=prof.get("train_env_steps"), episodes=prof.get("train_episodes"),
                          wall_minutes=prof.get("train_wall_minutes"),
                          init_from=str(module_folder(out, spec["init_from"], seed, prof))
                          if spec.get("init_from") else None,
                          **knobs)
        outcome = run_training(cfg, command=f"modpilot experiment {i}",
                               display=PlainProgress(_stderr) if progress else None)
        if outcome.signal:  # stopped by hand or by the sweep: not a result (a rerun resumes it)
            raise RunInterrupted(f"run {i} seed {seed} stopped by {outcome.signal} at {outcome.spent.env_steps} env "
                                 "steps; its checkpoint stands")
        module = outcome.module
    rows = read_episodes(run / "episodes.csv")
    success_score = sum(load_mission(m).curriculum.success_score for m in spec["missions"])
    scores = [float(r["score"]) for r in rows] or [float("nan")]
    if rows:  # no finished episode: nothing to draw (the table says "no episode finished")
        score_curves({i: run / "episodes.csv"}, folder / "scores.png",
                     title=f"Experiment {i}: {spec['what']}", success_score=success_score)
    contract = json.loads((module / "module.json").read_text())
    if len(spec["missions"]) > 1:  # one network on a combined mission: picture it as 3-1's chain
        _picture(i, [module], spec["what"], folder, 0.0, [f"network of {i}"] * 2)
    return Result(
        id=i, seed=seed, what=spec["what"], kind="train", episodes=len(rows), min_score=min(scores),
        max_score=max(scores), mean_score=sum(scores) / len(scores),
        score_successes=sum(float(r["score"]) >= success_score for r in rows),
        condition_successes=sum(r["success"] == "True" for r in rows),
        budget=adopted + f"{contract['env_steps']} env steps, {contract['episodes']} episodes, "
               f"{contract['wall_time_s'] / 60:.1f} min",
        paper=spec.get("paper", {}),
    )


def _fly(i, spec, prof, folder: Path, out: Path, seed: int) -> Result:
    modules = [module_folder(out, m, seed, prof) for m in spec["modules"]]
    episodes = prof["connected_episodes"] if spec["kind"] == "connected" else prof["eval_episodes"]
    offset = spec.get("alt_offset_ft", 0.0)
    report = evaluate(modules, episodes=episodes, seed=seed * 100_000, noise_scale=DEFAULT_NOISE_SCALE,
                      alt_offset_ft=offset)
    names = ([f"Module of {m}" for m in spec["modules"]] if len(modules) > 1
             else [f"network of {spec['modules'][0]}"] * 2)
    _picture(i, modules, spec["what"], folder, offset, names)
    return Result(
        id=i, seed=seed, what=spec["what"], kind=spec["kind"], episodes=episodes, min_score=report.min_score,
        max_score=report.max_score, mean_score=report.mean_score,
        score_successes=round(report.score_success_rate * episodes),
        condition_successes=round(report.success_rate * episodes),
        budget=f"{episodes} deterministic episodes, noise N={DEFAULT_NOISE_SCALE:g}, offset {offset:g} ft",
        paper=spec.get("paper", {}) or ({"claim": spec["paper_claim"]} if "paper_claim" in spec else {}),
        extra={"reasons": report.reasons, "handover_rate": report.handover_rate},
    )


def _picture(i: str, modules: list[Path], what: str, folder: Path, offset_ft: float, names: list[str]) -> None:
    """One deterministic flight from the fixed picture start: trajectory.json and .png."""
    picture = evaluate(modules, episodes=1, seed=TRAJECTORY_SEED, noise_scale=DEFAULT_NOISE_SCALE,
                       alt_offset_ft=offset_ft, record=True)
    (folder / "trajectory.json").write_text(json.dumps({"label": f"{i}: {picture.rows[0]['reason']}",
                                                        "names": names, "samples": picture.trajectories[0]}))
    trajectory_3d({f"{i}: {picture.rows[0]['reason']}": picture.trajectories[0]}, folder / "trajectory.png",
                  title=what, module_names=names)


def _figure(out: Path, ids: tuple[str, str], name: str, title: str) -> None:
    """Two experiments' pictures side by side (the paper's Figures 16 and 18), first seed."""
    files = []
    for i in ids:
        seeds = sorted((out / i).glob("seed-*/trajectory.json"))
        if not seeds:
            return
        files.append(seeds[0])
    pictures = [json.loads(f.read_text()) for f in files]
    trajectory_3d({p["label"]: p["samples"] for p in pictures}, out / name, title=title,
                  module_names={p["label"]: p["names"] for p in pictures})


def _mean_std(values: list[float], fmt: str = "{:.1f}") -> str:
    if len(values) == 1:
        return fmt.format(values[0])
    mean = statistics.fmean(values)
    return f"{fmt.format(mean)} ± {fmt.format(statistics.stdev(values))}"


def write_report(results: list[Result], out: Path, profile: str, prof: dict) -> Path:
    """results.md: one row per experiment; with several seeds each figure is mean ± std."""
    by_id: dict[str, list[Result]] = {}
    for r in results:
        by_id.setdefault(r.id, []).append(r)
    seeds = sorted({r.seed for r in results})
    lines = [f"# Experiments, profile `{profile}`", "", prof.get("description", ""), "",
             f"Seeds: {', '.join(map(str, seeds))}" + (" (figures: mean ± standard deviation over seeds)"
                                                         if len(seeds) > 1 else ""), "",
             "| expt | what | budget | ours: min / max / mean score | ours: successes (score >= R_s) "
             "| ours: successes (condition) | paper: min / max / mean | paper: successes |",
             "|---|---|---|---|---|---|---|---|"]
    for i, runs in by_id.items():
        runs = sorted(runs, key=lambda r: r.seed)
        r0 = runs[0]
        p = r0.paper
        paper = (f"{p['min']:.2f} / {p['max']:.2f} / {p['mean']:.2f}", str(p["successes"])) if "min" in p \
            else (p.get("claim", "-"), "-")
        flown = [r for r in runs if r.episodes]
        if flown:
            ours = " / ".join(_mean_std([getattr(r, k) for r in flown]) for k in ("min_score", "max_score",
                                                                                   "mean_score"))
        else:
            ours = "no episode finished"
        episodes = _mean_std([r.episodes for r in runs], "{:.0f}")
        budget = r0.budget if len(runs) == 1 else f"{len(runs)} seeds; seed {r0.seed}: {r0.budget}"
        lines.append(f"| {i} | {r0.what} | {budget} | {ours} | "
                     f"{_mean_std([r.score_successes for r in runs], '{:.1f}' if len(runs) > 1 else '{:.0f}')} of "
                     f"{episodes} | "
                     f"{_mean_std([r.condition_successes for r in runs], '{:.1f}' if len(runs) > 1 else '{:.0f}')} "
                     f"of {episodes} | {paper[0]} | {paper[1]} |")
        if len(runs) > 1 and r0.kind == "train":
            csvs = {f"seed {r.seed}": run_folder(out, i, r.seed) / "run" / "episodes.csv" for r in runs}
            score_spread(csvs, out / i / "scores.png", title=f"Experiment {i}: {r0.what} ({len(runs)} seeds)")
    _figure(out, ("3-1", "3-2"), "figure16.png", "modular (3-1) and single network (3-2), same start")
    _figure(out, ("4-1", "4-2"), "figure18.png", "4000 ft altitude offset: modular (4-1) and single network (4-2)")
    path = out / "results.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
