"""``modpilot ship-module``: a trained module made ready to ship in the repo.

From a run folder (``modpilot train --run-dir RUN``) it takes ``RUN/module`` and writes to
``OUT``: ``module.json`` (the contract), ``actor.pt`` (the actor alone, a few hundred kB;
exported from ``model.zip`` when the run predates it), ``training_curve.png`` and
``episodes.csv`` (the training record, small), ``eval.json`` (``modpilot eval`` on seeded
noisy starts) and ``MODEL_CARD.md``, which says who trained it how and what it does.
Replay buffers, checkpoints and TensorBoard logs stay in the run folder.
"""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from modpilot.companion.actor import ACTOR_FILE, Actor, export_actor
from modpilot.companion.contract import CONTRACT_FILE, MODEL_FILE, ModuleError, read_contract
from modpilot.companion.kinds import KINDS, entry_point
from modpilot.companion.residual import RESIDUAL_FILE, read_residual

from .config import DEFAULT_NOISE_SCALE, EVAL_EPISODES, EVAL_SEED, ITERATE_SNAPSHOT, SNAPSHOTS
from .evaluate import EvalReport, evaluate
from .plots import blocks_markdown, episode_blocks, read_episodes, score_curves


def ship_module(run_dir: str | Path, out: str | Path, title: str = "", episodes: int = EVAL_EPISODES,
                seed: int = EVAL_SEED, noise_scale: float = DEFAULT_NOISE_SCALE, notes: str = "",
                on_episode=None, snapshot: str = SNAPSHOTS[0], suite_dir: str | Path | None = None) -> Path:
    """Ship ``RUN/<snapshot>`` to ``out``; ``suite_dir`` (a ``modpilot suite --out`` folder) adds its table."""
    run = Path(run_dir).expanduser()
    module = snapshot_folder(run, snapshot)
    contract = read_contract(module)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # the contract as shipped: no machine's paths (the command's run folder as ~/..., modules/ relative)
    shipped = json.loads((module / CONTRACT_FILE).read_text())
    shipped["command"] = _portable(shipped.get("command", ""))
    if shipped.get("init_from"):  # a transfer's start: a shipped module's folder, written as the checkout's
        shipped["init_from"] = _portable(shipped["init_from"])
    (out / CONTRACT_FILE).write_text(json.dumps(shipped, indent=2))
    if (module / "evaluation.json").is_file():  # the evaluation that selected this snapshot
        shutil.copyfile(module / "evaluation.json", out / "selection.json")
    shipper = KINDS[contract.kind].shipper  # the kind's files (companion.kinds)
    if shipper is None:  # a kind no run makes (a guidance law is written by hand)
        raise ModuleError(f"{module}: neither {ACTOR_FILE} nor {MODEL_FILE}: not a trained module")
    entry_point(shipper)(run, module, out, contract, title)
    episodes_csv = run / "episodes.csv"
    rows = read_episodes(episodes_csv) if episodes_csv.exists() else []
    if rows:
        shutil.copyfile(episodes_csv, out / "episodes.csv")
        from modpilot.companion.missions import load_mission

        r_s = sum(load_mission(m).curriculum.success_score for m in contract.missions)
        score_curves({out.name: episodes_csv}, out / "training_curve.png",
                     title=title or f"{out.name}: {contract.aircraft}, {' + '.join(contract.missions)}",
                     success_score=r_s)
    report = evaluate([out], episodes=episodes, seed=seed, noise_scale=noise_scale, on_episode=on_episode)
    (out / "eval.json").write_text(json.dumps(report.to_dict(with_rows=True), indent=2))
    suite_md = ""
    if suite_dir is not None:
        suite_dir = Path(suite_dir).expanduser()
        for name in ("suite.md", "suite.png"):  # the table and picture; suite.json (every flight, MBs) stays there
            if not (suite_dir / name).is_file():
                raise ModuleError(f"{suite_dir}: no {name}; expected a `modpilot suite --out` folder")
            shutil.copyfile(suite_dir / name, out / name)
        suite_md = re.sub(r"^# (.*)$", r"**\1**", (suite_dir / "suite.md").read_text(), count=1, flags=re.M)
    selection = json.loads((out / "selection.json").read_text()) if (out / "selection.json").is_file() else None
    (out / "MODEL_CARD.md").write_text(model_card(out.name, title, contract, report,
                                                  out / "episodes.csv" if rows else None, notes, _shown(out),
                                                  suite_md=suite_md, selection=selection))
    return out


def snapshot_folder(run: Path, snapshot: str) -> Path:
    """The folder of ``RUN`` that ships: ``module`` (the last state), ``best`` or a DAgger run's evaluated
    iterate ``iterates/evalN`` (one picked on other seeds than the run's own evaluations)."""
    if snapshot in SNAPSHOTS:
        return run / snapshot
    if not re.fullmatch(ITERATE_SNAPSHOT.format(n=r"[1-9][0-9]*"), snapshot):
        raise ModuleError(f"snapshot {snapshot!r}: expected one of {SNAPSHOTS} or "
                          f"{ITERATE_SNAPSHOT.format(n='N')} (N a DAgger run's evaluation)")
    if not (run / snapshot).is_dir():
        kept = sorted((p.name for p in (run / "iterates").glob("eval*")), key=lambda n: int(n[4:]))
        raise ModuleError(f"{run}: no {snapshot}; its evaluated iterates: "
                          f"{', '.join(kept[:3] + ['...'] + kept[-3:] if len(kept) > 6 else kept) or 'none'}")
    return run / snapshot


# ---------------------------------------------------------------- the kinds' shippers (companion.kinds)
def ship_actor(run: Path, module: Path, out: Path, contract, title: str) -> None:
    """A trained actor: ``actor.pt`` (exported from ``model.zip`` when the run predates it), checked to load."""
    if (module / ACTOR_FILE).is_file():
        shutil.copyfile(module / ACTOR_FILE, out / ACTOR_FILE)
    elif (module / MODEL_FILE).is_file():
        from stable_baselines3 import SAC

        export_actor(SAC.load(module / MODEL_FILE, device="cpu"), out / ACTOR_FILE)
    else:
        raise ModuleError(f"{module}: neither {ACTOR_FILE} nor {MODEL_FILE}: not a trained module")
    Actor(out / ACTOR_FILE)  # it loads


def ship_residual(run: Path, module: Path, out: Path, contract, title: str) -> None:
    """A residual: ``residual.toml`` and its base module (self-contained), then its actor."""
    if (module / RESIDUAL_FILE).is_file():
        shutil.copyfile(module / RESIDUAL_FILE, out / RESIDUAL_FILE)
        base, _ = read_residual(module)
        if base.parent == module.resolve():
            shutil.copytree(base, out / base.name, dirs_exist_ok=True)
    ship_actor(run, module, out, contract, title)


def ship_learned(run: Path, module: Path, out: Path, contract, title: str) -> None:
    """A network over features: ``network.pt`` (checked to load) and the DAgger run's records and curve."""
    from modpilot.companion.learned import NETWORK_FILE, load_learned

    shutil.copyfile(module / NETWORK_FILE, out / NETWORK_FILE)
    load_learned(out)  # it loads
    for record in ("iterations.csv", "evaluations.csv"):
        if (run / record).is_file():
            shutil.copyfile(run / record, out / record)
    if (run / "evaluations.csv").is_file():
        selected = module / "evaluation.json"  # best/ and iterates/evalN/ say which evaluation they are
        shipped = json.loads(selected.read_text())["evaluation"] if selected.is_file() else None
        learning_curve(run / "evaluations.csv", out / "learning_curve.png",
                       title or f"{out.name}: {contract.aircraft}, {' + '.join(contract.missions)}", shipped=shipped)


def learning_curve(evaluations_csv: Path, png: Path, title: str, shipped: int | None = None) -> None:
    """Success of the deterministic evaluations over the run's process CPU-minutes (a DAgger run's curve);
    the ring marks evaluation ``shipped`` (default: the run's best)."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(evaluations_csv.open()))
    x = [float(r["process_cpu_minutes"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    ax.plot(x, [float(r["success"]) for r in rows], marker="o", label="success")
    ax.plot(x, [float(r["crash"]) / float(r["episodes"]) for r in rows], marker=".", color="C3", label="crash")
    if shipped is None:
        best = [i for i, r in enumerate(rows) if r["best"] == "True"]
        ring, label = (best[-1], "best") if best else (None, "")
    else:
        ring = next((i for i, r in enumerate(rows) if int(r["evaluation"]) == shipped), None)
        label = f"shipped (evaluation {shipped})"
    if ring is not None:
        ax.scatter([x[ring]], [float(rows[ring]["success"])], s=120, facecolors="none", edgecolors="k", label=label)
    ax.set_xlabel("CPU-minutes of the training process")
    ax.set_ylabel(f"share of {rows[0]['episodes'] if rows else ''} evaluation flights")
    ax.set_ylim(0, 1.02)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def _portable(command: str) -> str:
    """The training command with this checkout's absolute paths (modules/, its folders) made relative
    and the home folder written as ~: a card names no machine's paths."""
    from modpilot.modules import MODULES_DIR

    return command.replace(str(MODULES_DIR.parent) + "/", "").replace(str(Path.home()), "~")


def _shown(path: Path) -> str:
    """A path as a card shows it: relative to the working folder when inside it, else with ~."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path).replace(str(Path.home()), "~")


def _epochs_text(epochs) -> str:
    return f" or {epochs:g} passes over the data, whichever is more" if epochs else ""


def _telemetry_text(h: dict) -> str:
    """How the student's telemetry was drawn in training, as the card says it."""
    if h.get("link"):
        teacher = "; the teacher labelled from the true state (privileged)" if h.get("privileged_teacher") else ""
        families = " | ".join(f"`{spec}`" for spec in h["link"])
        return f"over the link families {families}, one drawn per flight{teacher}"
    return "drawn per flight (perfect, 1-3 steps late, noisy)" if h.get("sensor_mix") else "perfect"


def _decision_lines(contract) -> list[str]:
    """The decision period, where the module holds its action for more than one agent step."""
    if contract.action_repeat == 1:
        return []
    from modpilot.companion.missions import load_mission

    step_s = load_mission(contract.missions[0]).agent_step_s
    return [f"- a decision every {contract.action_repeat} agent steps ({contract.action_repeat * step_s:g} s), the "
            "action held in between (`action_repeat` in module.json)"]


def _fine_tuning_line(contract) -> str:
    """A PPO fine-tuning of a student (training.finetune), as the card says it."""
    h, p = contract.hyperparameters, contract.hyperparameters.get("ppo", {})
    family = f"flights drawn from the family `{h['scenario']}`; " if h.get("scenario") else ""
    return (f"- learner: PPO fine-tuning of the student `{_shown(Path(contract.init_from))}` (training.finetune): "
            f"its network is the actor, a critic {h.get('net_arch')} beside it; reward `{contract.reward}`; "
            f"{h.get('envs')} envs, rollouts of {p.get('n_steps')} steps per env, batch {p.get('batch_size')}, "
            f"{p.get('n_epochs')} epochs, lr {h.get('learning_rate')}, log-std from {p.get('log_std_init')}; "
            f"critic warm-up {p.get('critic_warmup_steps', 0):,} env steps, anchor to the initial student "
            f"{p.get('anchor_weight', 0.0)} halved every {p.get('anchor_half_life_steps', 0):,} env steps; "
            f"{family}telemetry in training: {_telemetry_text(h)}")


def _learned_lines(contract) -> list[str]:
    h = contract.hyperparameters
    family = f"flights drawn from the family `{h['scenario']}` (not the mission's own); " if h.get("scenario") else ""
    learner = _fine_tuning_line(contract) if contract.algo == "ppo" else (
        f"- learner: DAgger (training.dagger) taught by `{h.get('teacher')}`: {h.get('dagger_episodes')} flights per "
        f"iteration, the teacher flying a flight with probability {h.get('dagger_beta')} ** iteration, "
        f"{h.get('dagger_gradient_steps')} Adam steps{_epochs_text(h.get('dagger_epochs'))} "
        f"(lr {h.get('learning_rate')}, batch {h.get('batch_size')}) per iteration over the aggregated data"
        f"{' and its left-right mirror image' if h.get('dagger_mirror') else ''}; "
        f"{family}telemetry in training: {_telemetry_text(h)}; "
        f"{h.get('process_cpu_minutes')} CPU-minutes of the training process up to this network")
    teacher = ("the student it started from is not on board either" if contract.algo == "ppo"
               else "the teacher is a training-time label and is not on board")
    return [
        learner,
        "",
        "## What flies at run time",
        "",
        f"- **the network decides every action**: an MLP {h.get('actor_net_arch', h.get('net_arch'))} (ReLU, tanh-squashed into the action box; "
        f"`network.pt`, torch only); {teacher}",
        f"- its input: the feature set `{contract.features}` of `companion.features` -- state estimation only (the "
        "geometry in the own-ship's heading frame, the target's velocity, turn and climb rate from a 6 s "
        "least-squares track fit, closure and line-of-sight rate, the module's own last actions"
        + (" and their moving averages" if contract.features in ("ego-v2", "ego-v3") else "")
        + ("; the geometry in the target's frame, the aspect counted round" if contract.features == "ego-v3" else "")
        + ")",
        *_decision_lines(contract),
        f"- flight mode: `{contract.flight_mode}`"
        + (" (the vehicle's inner loops fly the roll / pitch the network asks for)" if contract.flight_mode ==
           "stabilised" else " (the network moves the surfaces directly, as the paper's modules do)"),
        "",
    ]


def model_card(name: str, title: str, contract, report: EvalReport, episodes_csv: Path | None, notes: str,
               where: str = "", suite_md: str = "", selection: dict | None = None) -> str:
    h = contract.hyperparameters
    blocks = ""
    if episodes_csv is not None:
        count = len(read_episodes(episodes_csv))
        blocks = blocks_markdown(episode_blocks(episodes_csv, block=max(25, -(-count // 12))))
    lines = [
        f"# {name}: {title}" if title else f"# {name}",
        "",
        f"**Aircraft** `{contract.aircraft}` · **mission** {' + '.join(contract.missions)} · "
        f"**reward** `{contract.reward}` · observation v{contract.observation_version} "
        f"({contract.observation_size} inputs) · action mapping v{contract.action_mapping_version}",
        "",
        "## How it was trained",
        "",
        f"- command: `{_portable(contract.command)}` (the checkout's own paths relative, the home folder as ~)",
        f"- seed {contract.seed}; {contract.env_steps:,} env steps; {contract.episodes} episodes; "
        f"{contract.wall_time_s / 60:.1f} min of wall time on {contract.machine}",
        f"- initialised from: {_portable(contract.init_from) if contract.init_from else 'scratch'}",
        *([f"- kind `{contract.kind}`: a correction learned over `{h.get('residual_over')}` "
           f"(authority {h.get('residual_scale')} of s_x, s_y, tau, rho; companion.residual)"]
          if contract.kind == "residual" else []),
        *([f"- selected by evaluation {selection['evaluation']} at {selection['env_steps']:,} env steps, "
           f"{selection['cpu_minutes']:.1f} CPU-minutes into the run: {selection['success']:.0%} of "
           f"{selection['episodes']} flights of {' + '.join(selection.get('missions', contract.missions))} "
           f"on seeds {selection['seeds'][0]}..{selection['seeds'][-1]} (`selection.json`; the suite below "
           f"uses other seeds)"] if selection else []),
        *([f"- SAC: net {h.get('net_arch')}, lr {h.get('learning_rate')}, batch {h.get('batch_size')}, "
           f"train_freq {h.get('train_freq')}, gradient_steps {h.get('gradient_steps')}, gamma {h.get('gamma')}, "
           f"tau {h.get('tau')}; curriculum {h.get('curriculum')} (counting {h.get('curriculum_counts')})"]
          if contract.kind != "learned" else _learned_lines(contract)),
        f"- code: {contract.code_version}",
        "",
        "![learning curve](learning_curve.png)" if contract.kind == "learned" else "![training curve](training_curve.png)",
        "",
    ]
    if blocks:
        lines += ["Training progress (from `episodes.csv`):", "", blocks, ""]
    reasons = ", ".join(f"{k} {v}" for k, v in report.reasons.items())
    lines += [
        "## Evaluation",
        "",
        f"`modpilot eval {where or name} --episodes {report.episodes} --seed {report.seed} --noise {report.noise_scale:g}`: "
        f"{report.episodes} deterministic episodes from seeded noisy starts (Table 4 noise, N = "
        f"{report.noise_scale:g}), seeds {report.seed}..{report.seed + report.episodes - 1}.",
        "",
        "| figure | value |",
        "|---|---|",
        f"| score min / max / mean | {report.min_score:.1f} / {report.max_score:.1f} / {report.mean_score:.1f} |",
        f"| success (condition: the mission's success condition ended the episode) | {report.success_rate:.0%} |",
        f"| success (score >= R_s) | {report.score_success_rate:.0%} |",
        f"| terminations | {reasons} |",
        f"| mean final distance D | {report.mean_final_distance_km:.2f} km |",
        "",
        "Every episode is in `eval.json`.",
        "",
    ]
    if suite_md:
        lines += ["## The suite (seeds disjoint from training and selection)", "",
                  "![suite](suite.png)", "", suite_md.strip(), ""]
    if notes:
        lines += ["## Notes", "", notes.strip(), ""]
    return "\n".join(lines)
