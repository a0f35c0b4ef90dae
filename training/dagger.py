"""``modpilot train --algo dagger``: a learned module taught by a teacher on the states it visits.

DAgger (Ross, Gordon and Bagnell 2011) with a teacher module (default: the classical
guidance law of the mission's kind, ``modules/baseline/pursuit-*``) and a student network
over a feature set (``companion.features``; the student is a ``companion.learned`` module):

1. each iteration flies ``dagger_episodes`` flights of the run's mission over its scenario
   family (the mission's, or ``scenario``: e.g. ``track-any-rough``, the family in rough air);
   the teacher flies a whole flight with probability ``beta ** iteration`` (always in
   iteration 0), the student otherwise. The teacher is run alongside on every step either way
   -- on the same observation, keeping its own state (target track, integrators) -- and its
   action labels the student's features of that state. Over a degraded link (``link``: a
   family of ``sitl.link_spec`` drawn per flight) a *privileged* teacher (``privileged_teacher``)
   sees the true state instead (teacher-student distillation with an asymmetric observation):
   its label is what to do where the aircraft really is, learned by a student that sees only
   the late, sparse, noisy telemetry. A teacher with control loops tracks the
   action that was flown (``GuidancePilot.track``: its integrators follow the student's, as a PID
   in tracking mode), so that its label is what it would do from the state the student made,
   not an answer wound up against errors it never controlled;
2. every (features, teacher action) pair joins the aggregated data set -- with ``dagger_mirror``
   its left-right mirror image too (``companion.features``: a right turn's state and label
   reflected are a left turn's, for a symmetric aircraft and teacher);
3. the student network is fitted to the whole data set (``dagger_gradient_steps`` Adam steps
   of mean squared error in the action box, warm-started from the last iteration; with
   ``dagger_epochs`` at least that many passes over the data, so the fit grows with the data set);
4. every ``eval_every`` env steps the student flies ``eval_episodes`` fixed seeds
   (``training.eval_callback.EVAL_SEED`` + i: never the training or the suite's seeds)
   deterministically, alone; the best evaluation is kept in ``RUN/best/`` (DAgger's iterates
   are not monotone: the best iterate is the one to ship).

With ``range_curriculum`` R the training flights draw from the family narrowed to a share of its
difficulty ranges (``training.range_curriculum``: wind, turbulence, gusts, the target's turn and
climb rates, from their gentle end), R at first and R more each time an evaluation holds, until
the whole family; the evaluations always fly the whole family.

At run time only the student flies: its decisions come from the network; the teacher is a
training-time label. The input normalisation (mean and spread per feature) is fixed from
iteration 0's data and saved in ``network.pt``.

The run folder::

    config.json          the TrainConfig
    iterations.csv       one row per iteration (flights, who flew, success, data size, loss, CPU)
    evaluations.csv      the deterministic evaluations (the columns of training.eval_callback)
    checkpoint/          data.npz (the aggregated data), network.pt, optimiser.pt, state.json
                         (iteration, counters, evaluation history, numpy and torch random state)
    best/                module.json + network.pt + evaluation.json: the best evaluated student
    iterates/evalN/      the same for every evaluated student (a few hundred kB each): iterates to compare
                         on a suite, or to join in an ensemble (``modpilot ensemble``)
    module/              the student at the end

Resuming (the same command again) continues exactly: the data set, the network, Adam's
moments, the random state, the counters and the best so far; ``--cpu-minutes`` counts the
process CPU of every session of the run together.
"""
from __future__ import annotations

import csv
import json
import math
import shlex
import signal
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import median

import numpy as np
import torch

from modpilot.companion.action import ACTION_MIRROR
from modpilot.companion.contract import Contract, write_contract
from modpilot.companion.features import make_features
from modpilot.companion.learned import NETWORK_FILE, LearnedPilot, Network, build_network, squash
from modpilot.companion.missions import load_mission
from modpilot.companion.policy import load_pilot
from modpilot.sitl import load_scenario

from .config import TrainConfig, resume_changes
from .dagger_workers import fly_all, process_cpu_s
from .env import MissionEnv, combined_scenario
from .eval_callback import EVAL_FIELDS, EVAL_SEED
from .evaluate import fly_episode
from .range_curriculum import narrowed
from .sensing import SensorFamily, load_links

ITERATION_FIELDS = ("iteration", "env_steps", "episodes", "teacher_flights", "student_flights", "successes",
                    "samples", "loss", "process_cpu_minutes", "wall_s")
BATCH_SIZE = 512
JUMP_START_HOLDS = 0.04  # --jump-start, --range-curriculum: an evaluation "holds" within 2 flights of 50 of the best
STD_FLOOR = 0.05  # features are scaled near 1: a constant feature must not blow up the normalisation
ACTION_WEIGHT = torch.tensor([1.0, 1.0, 2.0, 1.0])  # tau spans 0..1, the others -1..1: the same weight per range


@dataclass(frozen=True)
class Flight:
    """One training flight: the student's features and the teacher's labels per step, the flown actions and
    rewards, the features after the last step, whether it ended (not timed out), and the env's last info."""

    x: np.ndarray
    labels: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    last_x: np.ndarray
    terminated: bool
    info: dict


class Interrupted(Exception):
    """Ctrl-C / SIGTERM during an iteration: it is dropped, the last checkpoint stands."""


class Stop:
    """SIGINT / SIGTERM: the iteration in flight stops at its next agent step (``check``)."""

    def __init__(self):
        self.requested = False
        self._old = {s: signal.signal(s, self._request) for s in (signal.SIGINT, signal.SIGTERM)}

    def _request(self, *_args) -> None:
        self.requested = True

    def check(self) -> None:
        if self.requested:
            raise Interrupted

    def close(self) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)


def _contract(cfg: TrainConfig, command: str, state: dict, cpu_s: float | None = None) -> Contract:
    return Contract(kind="learned", algo="dagger", aircraft=cfg.aircraft, missions=list(cfg.missions),
                    reward=cfg.reward, command=command, seed=cfg.seed, init_from=cfg.init_from,
                    features=cfg.features, flight_mode=cfg.flight_mode, action_repeat=cfg.action_repeat,
                    env_steps=state["env_steps"],
                    episodes=state["episodes"], wall_time_s=round(state["wall_s"], 1),
                    hyperparameters={"teacher": _relative(cfg.teacher), "net_arch": list(cfg.net_arch),
                                     "learning_rate": cfg.learning_rate, "dagger_episodes": cfg.dagger_episodes,
                                     "dagger_beta": cfg.dagger_beta,
                                     "dagger_gradient_steps": cfg.dagger_gradient_steps,
                                     "dagger_epochs": cfg.dagger_epochs,
                                     "dagger_mirror": cfg.dagger_mirror,
                                     "teacher_tracking_s": cfg.teacher_tracking_s,
                                     "jump_start_s": cfg.jump_start_s,
                                     "range_curriculum": cfg.range_curriculum,
                                     "batch_size": BATCH_SIZE, "sensor_mix": cfg.sensor_mix,
                                     "link": [_link_text(spec) for spec in cfg.link or []],
                                     "privileged_teacher": cfg.privileged_teacher,
                                     "scenario": _relative(cfg.scenario),
                                     # the training process's CPU up to this network (all sessions)
                                     "process_cpu_minutes": round((state["cpu_s"] if cpu_s is None else cpu_s) / 60.0,
                                                                  2)})


def _relative(path: str | None) -> str | None:
    """A shipped module's path as its name under modules/ (no machine path in a card)."""
    if not path:
        return path
    from modpilot.modules import MODULES_DIR

    try:
        return str(Path(path).resolve().relative_to(MODULES_DIR.resolve()))
    except ValueError:
        return str(path).replace(str(Path.home()), "~")


def _link_text(spec: str) -> str:
    """A link family for a card: a shipped name or JSON as given, a file as `_relative` writes it."""
    return spec if spec.lstrip().startswith("{") or not Path(spec).expanduser().exists() else str(_relative(spec))


class Dagger:
    """One run: the data, the student, the teacher, the counters; ``run()`` until a budget stops it."""

    def __init__(self, cfg: TrainConfig, command: str = ""):
        cfg.validate()
        torch.set_num_threads(cfg.torch_threads)
        self.cfg, self.command = cfg, command or shlex.join(sys.argv)
        self.run_dir = Path(cfg.run_dir).expanduser()
        self.ckpt = self.run_dir / "checkpoint"
        self.mission = load_mission(cfg.missions[0])
        self.step_s = self.mission.agent_step_s
        self.teacher = load_pilot(cfg.teacher, mission=cfg.missions[0])
        # the student's telemetry on training flights: a link family (--link), the sensor mix, or perfect
        self.sensor = load_links(cfg.link) if cfg.link else SensorFamily() if cfg.sensor_mix else None
        features = make_features(cfg.features, self.step_s)
        self.size, self.mirror = features.size, features.mirror.astype(np.float32)
        torch.manual_seed(cfg.seed)  # the first weights, then the minibatches: all from the run's seed
        self.net = build_network(self.size, cfg.net_arch)
        self.optimiser = torch.optim.Adam(self.net.parameters(), lr=cfg.learning_rate)
        self.x = np.zeros((0, self.size), np.float32)
        self.y = np.zeros((0, 4), np.float32)
        self.mean = self.std = None
        if cfg.init_from:  # transfer (Experiment 2): another learned module's weights and input normalisation
            self._init_from(cfg.init_from)
        self.state = {"iteration": 0, "env_steps": 0, "episodes": 0, "cpu_s": 0.0, "wall_s": 0.0,
                      "next_eval": 0, "evaluations": [], "best": None, "stop_reason": None,
                      "jump_start_s": cfg.jump_start_s, "reach": cfg.range_curriculum or 1.0}
        self.rng = np.random.default_rng(cfg.seed)
        self._stop: Stop | None = None  # while run() runs
        self.overridden: list[str] = []  # what a resume with --override changed (config.resume_changes)
        # --range-curriculum: the family whose ranges the training flights narrow (evaluations fly it whole)
        self.family = load_scenario(cfg.scenario or combined_scenario([self.mission])) if cfg.range_curriculum else None

    def _init_from(self, folder: str) -> None:
        from modpilot.companion.contract import ModuleError, read_contract, resolve_module

        folder = resolve_module(folder)
        contract = read_contract(folder)
        if contract.kind != "learned":
            raise ModuleError(f"--init-from {folder}: a {contract.kind!r} module; --algo dagger starts from a learned "
                              "module's network")
        network = Network.load(folder / NETWORK_FILE)
        if network.features != self.cfg.features or network.hidden != list(self.cfg.net_arch):
            raise ModuleError(f"--init-from {folder}: its network is {network.hidden} over {network.features!r}, this "
                              f"run's {list(self.cfg.net_arch)} over {self.cfg.features!r}: give the same --net-arch "
                              "and --features")
        self.net = network.net
        self.net.train()
        self.optimiser = torch.optim.Adam(self.net.parameters(), lr=self.cfg.learning_rate)
        self.mean, self.std = network.mean.numpy(), network.std.numpy()

    # ------------------------------------------------------------------ the run folder
    def open(self) -> bool:
        """Create the run folder, or resume it; True when resuming."""
        config = asdict(self.cfg)
        if (self.ckpt / "state.json").is_file():
            saved = json.loads((self.run_dir / "config.json").read_text())
            self.overridden = resume_changes(self.run_dir, saved, config, self.cfg.override)
            self._load()
            # a kill between a CSV row and its checkpoint: the rows the checkpoint does not know go
            _cut_csv(self.run_dir / "iterations.csv", "iteration", self.state["iteration"])
            _cut_csv(self.run_dir / "evaluations.csv", "evaluation", len(self.state["evaluations"]))
            (self.run_dir / "config.json").write_text(json.dumps(config, indent=2))  # the budget as now given
            return True
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "config.json").write_text(json.dumps(config, indent=2))
        return False

    def _load(self) -> None:
        data = np.load(self.ckpt / "data.npz")
        self.x, self.y, self.mean, self.std = data["x"], data["y"], data["mean"], data["std"]
        network = Network.load(self.ckpt / NETWORK_FILE)
        self.net = network.net
        self.net.train()
        self.optimiser = torch.optim.Adam(self.net.parameters(), lr=self.cfg.learning_rate)
        self.optimiser.load_state_dict(torch.load(self.ckpt / "optimiser.pt", weights_only=True))
        for group in self.optimiser.param_groups:  # Adam's moments resume; its step is the config's (--override)
            group["lr"] = self.cfg.learning_rate
        self.state = json.loads((self.ckpt / "state.json").read_text())
        self.rng.bit_generator.state = self.state.pop("numpy_rng")
        torch.set_rng_state(torch.as_tensor(self.state.pop("torch_rng"), dtype=torch.uint8))

    def _checkpoint(self) -> None:
        self.ckpt.mkdir(parents=True, exist_ok=True)
        tmp = self.ckpt / "data.tmp.npz"
        np.savez(tmp, x=self.x, y=self.y, mean=self.mean, std=self.std)
        tmp.replace(self.ckpt / "data.npz")
        self._network().save(self.ckpt / NETWORK_FILE)
        torch.save(self.optimiser.state_dict(), self.ckpt / "optimiser.tmp")
        (self.ckpt / "optimiser.tmp").replace(self.ckpt / "optimiser.pt")
        state = {**self.state, "numpy_rng": self.rng.bit_generator.state,
                 "torch_rng": torch.get_rng_state().tolist()}
        (self.ckpt / "state.tmp").write_text(json.dumps(state))
        (self.ckpt / "state.tmp").replace(self.ckpt / "state.json")  # last: the checkpoint is whole

    def _contract(self, cpu_s: float | None = None) -> Contract:
        """The card of the student as it is now (``cpu_s``: the run's CPU up to it)."""
        return _contract(self.cfg, self.command, self.state, cpu_s)

    def _network(self) -> Network:
        return Network(self.net, self.cfg.features, self.cfg.net_arch, self.mean, self.std)

    def _write_module(self, folder: Path, evaluation: dict | None = None) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self._network().save(folder / NETWORK_FILE)
        write_contract(folder, self._contract(self._cpu_now()))
        if evaluation is not None:
            (folder / "evaluation.json").write_text(json.dumps(evaluation, indent=2))

    def _append(self, name: str, fields: tuple, row: dict) -> None:
        path = self.run_dir / name
        new = not path.exists()
        with path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            if new:
                writer.writeheader()
            writer.writerow({k: row.get(k) for k in fields})

    # ------------------------------------------------------------------ flying
    def _student(self) -> LearnedPilot:
        self.net.eval()
        return LearnedPilot(self._network(), self._contract(), self.step_s, "student")

    def _env(self, sensor=None, training: bool = False) -> MissionEnv:
        """A flight's env; a training flight's family narrowed to the run's reach (``--range-curriculum``)."""
        scenario = self.cfg.scenario
        if training and self.family is not None:
            scenario = narrowed(self.family, self.state.get("reach", 1.0))
        return MissionEnv(self.cfg.aircraft, [self.mission], reward=self.cfg.reward, sensor=sensor,
                          scenario=scenario, flight_mode=self.cfg.flight_mode,
                          privileged=self.cfg.privileged_teacher)

    def _teacher_view(self, env: MissionEnv, obs: np.ndarray) -> np.ndarray:
        """What the teacher labels from: the true state's observation when it is privileged, else the student's."""
        return env.truth if self.cfg.privileged_teacher else obs

    def _fly_planned(self, seed: int, by_teacher: bool, guided_steps: int) -> Flight:
        """A flight of an iteration's plan, by the teacher or by this iteration's student (``_flight_student``)."""
        return self._fly(None if by_teacher else self._flight_student, seed, guided_steps)

    def _fly(self, student: LearnedPilot | None, seed: int, guided_steps: int = 0) -> Flight:
        """One flight (the student's, or the teacher's when ``student`` is None), the teacher labelling each step;
        on a student's flight the teacher flies the first ``guided_steps`` (Jump-Start RL's guide)."""
        env = self._env(self.sensor, training=True)
        obs, _ = env.reset(seed=seed)
        trim = env.world.trim.throttle_norm if env.world.trim else None
        features = make_features(self.cfg.features, self.step_s)
        features.reset(0.7 if trim is None else trim)
        self.teacher.reset(trim_throttle=trim)
        if student is not None:
            student.reset(trim_throttle=trim)
        xs, ys, actions, rewards = [], [], [], []
        while True:
            self._check_stop()
            label = np.asarray(self.teacher.act(self._teacher_view(env, obs)), dtype=np.float32)
            x = features(obs)
            action = self._flown(student, obs, label, len(xs) < guided_steps)
            features.record(action)
            xs.append(x)
            ys.append(label)
            actions.append(action)
            obs, reward, terminated, truncated, info = env.step(action)
            rewards.append(reward)
            if terminated or truncated:
                break
        flight = Flight(np.asarray(xs, np.float32), np.asarray(ys, np.float32), np.asarray(actions, np.float32),
                        np.asarray(rewards, np.float32), features(obs).astype(np.float32), bool(terminated), info)
        env.close()
        return flight

    def _flight_flown(self, x: np.ndarray, actions: np.ndarray, rewards: np.ndarray, last_x: np.ndarray,
                      terminated: bool, by_teacher: bool) -> None:
        """A flight's transitions (features, flown action, reward; ``last_x`` the features after its last step), for
        a learner that keeps them (training.dagger_sac); DAgger itself keeps the labels alone."""

    def _flown(self, student: LearnedPilot | None, obs: np.ndarray, label: np.ndarray, guided: bool) -> np.ndarray:
        """The action flown at a step: the teacher's label on its own flights and while it guides a student's,
        else the student's (and the teacher's control loops follow it)."""
        if student is None:
            return label
        if guided:  # the student's estimation sees the flight and remembers the flown action, as if its own
            student.features(obs)
            student.features.record(label)
            return label
        action = np.asarray(student.act(obs), dtype=np.float32)
        if hasattr(self.teacher, "track"):
            self.teacher.track(action, self.cfg.teacher_tracking_s)  # its loops follow what was flown
        return action

    def _guided_steps(self) -> int:
        """Jump-Start RL (Uchendu et al. 2023), its random-switch form: the teacher flies the first U(0, H) seconds
        of a student's flight, H the run's current horizon (``--jump-start``, halved each time an evaluation holds)."""
        horizon_s = self.state.get("jump_start_s", 0.0)
        return int(self.rng.uniform(0.0, horizon_s) / self.step_s) if horizon_s > 0 else 0

    # ------------------------------------------------------------------ learning
    def fit_steps(self, samples: int) -> int:
        """Adam steps of one iteration's fit: ``dagger_gradient_steps``, or ``dagger_epochs`` passes over
        ``samples`` in minibatches of BATCH_SIZE where that is more."""
        return max(self.cfg.dagger_gradient_steps, math.ceil(self.cfg.dagger_epochs * samples / BATCH_SIZE))

    def _fit(self) -> float:
        """``fit_steps`` Adam steps of weighted MSE over the aggregated data."""
        self.net.train()
        x = (torch.as_tensor(self.x) - torch.as_tensor(self.mean)) / torch.as_tensor(self.std)
        y = torch.as_tensor(self.y)
        losses = []
        for step in range(self.fit_steps(len(x))):
            if step % 100 == 0:
                self._check_stop()
            idx = torch.randint(len(x), (BATCH_SIZE,))
            loss = ((squash(self.net(x[idx])) - y[idx]) ** 2 * ACTION_WEIGHT).mean()
            self.optimiser.zero_grad()
            loss.backward()
            self.optimiser.step()
            losses.append(loss.item())
        return float(np.mean(losses[-200:]))

    def evaluate(self) -> dict:
        """The student alone, deterministic, on the fixed evaluation seeds: over the run's link family when
        it has one (each seed draws the same link every time), else on perfect telemetry."""
        self._eval_student = self._student()
        self._eval_link = load_links(self.cfg.link) if self.cfg.link else None
        rows = fly_all(self, "_fly_evaluation", [(EVAL_SEED + i,) for i in range(self.cfg.eval_episodes)],
                       self.cfg.workers, self._check_stop)
        n = len(rows)
        reasons = [r["reason"] for r in rows]
        times = [r["time_to_success_s"] for r in rows if r["success"] and r.get("time_to_success_s") is not None]
        return {"env_steps": self.state["env_steps"], "episodes": n,
                "success": sum(r["success"] for r in rows) / n,
                **{k: reasons.count(k) for k in ("crash", "overtake", "near_miss", "timeout")},  # flights
                "time_to_success_s": median(times) if times else math.nan,
                "mean_score": float(np.mean([r["score"] for r in rows]))}  # what modpilot eval's mean_score repeats

    def eval_command(self, module: Path) -> str:
        """The ``modpilot eval`` line that flies ``module`` on this run's evaluation flights: its seeds, start
        (the nominal one: noise 0), scenario, link families and aircraft -- the numbers of evaluations.csv."""
        words = ["modpilot", "eval", str(module), "--mission", self.cfg.missions[0], "--aircraft", self.cfg.aircraft,
                 "--seed", str(EVAL_SEED), "--episodes", str(self.cfg.eval_episodes), "--noise", "0"]
        if self.cfg.scenario:
            words += ["--scenario", self.cfg.scenario]
        if self.cfg.link:
            words += ["--link", *self.cfg.link]
        return shlex.join(words)

    def _fly_evaluation(self, seed: int) -> dict:
        """One evaluation flight of ``_eval_student`` (its row of ``training.evaluate.fly_episode``)."""
        self._check_stop()
        env = self._env(self._eval_link)
        row = fly_episode(env, [self._eval_student], seed)
        env.close()
        return row

    # ------------------------------------------------------------------ the loop
    def _budget_left(self) -> str | None:
        """Why the run stops now (a budget spent, the goal reached), or None: checked between iterations."""
        cfg, s = self.cfg, self.state
        cpu, wall = s["cpu_s"], s["wall_s"]
        if cfg.cpu_minutes is not None and cpu >= cfg.cpu_minutes * 60.0:
            return f"--cpu-minutes {cfg.cpu_minutes:g} spent ({cpu / 60.0:.1f} CPU-minutes over the run)"
        if cfg.wall_minutes is not None and wall >= cfg.wall_minutes * 60.0:
            return f"--wall-minutes {cfg.wall_minutes:g} spent"
        if cfg.episodes is not None and s["episodes"] >= cfg.episodes:
            return f"--episodes {cfg.episodes} flown"
        if cfg.episodes is None and cfg.env_steps is not None and s["env_steps"] >= cfg.env_steps:
            return f"--env-steps {cfg.env_steps} flown"
        if cfg.stop_at is not None and s["best"] is not None and s["best"]["success"] >= cfg.stop_at:
            return f"--stop-at {cfg.stop_at:g} reached ({s['best']['success']:.0%})"
        return None

    def _check_stop(self) -> None:
        if self._stop is not None:
            self._stop.check()

    def _cpu_now(self) -> float:
        """The run's process CPU seconds (user + system; its --workers too), every session of it together."""
        return self._cpu_base + process_cpu_s()

    def _wall_now(self) -> float:
        return self._wall_base + time.perf_counter()

    def run(self, log=print) -> Path | None:
        """Iterate until a budget stops the run; the module folder (None if no iteration was ever whole)."""
        resuming = self.open()
        s = self.state
        self._cpu_base = s["cpu_s"] - process_cpu_s()
        self._wall_base = s["wall_s"] - time.perf_counter()
        if resuming:
            log(f"resuming {self.run_dir}: iteration {s['iteration']}, {s['env_steps']} env steps, "
                f"{s['cpu_s'] / 60.0:.1f} CPU-minutes, best {_best_text(s['best'])}")
            if self.overridden:
                log(f"  --override: from iteration {s['iteration'] + 1} on {', '.join(self.overridden)}")
        fresh = json.loads(json.dumps(s))  # the state before this session's first iteration
        self._stop = Stop()
        reason = self._budget_left()
        if reason is not None and resuming:
            reason += (" before this session: nothing to do. The budget counts the whole run -- give a larger one "
                       "to continue (e.g. --cpu-minutes "
                       f"{math.ceil(s['cpu_s'] / 60.0) + 30}), or another --run-dir for a new run")
        try:
            while reason is None:
                self._iteration(log)
                s["cpu_s"], s["wall_s"] = self._cpu_now(), self._wall_now()
                self._checkpoint()
                reason = self._budget_left()
        except Interrupted:
            if (self.ckpt / "state.json").is_file():
                self._load()  # the last whole iteration, as a resume will find it
            else:  # nothing whole yet: the run is as new
                self.state, self.mean = fresh, None
            reason = (f"interrupted: iteration {self.state['iteration'] + 1} dropped, the last whole iteration "
                      f"({self.state['iteration']}) stands in {self.run_dir}: run the same command to resume")
        finally:
            self._stop.close()
        s = self.state
        s["stop_reason"] = reason
        self.interrupted = reason.startswith("interrupted")
        if self.mean is not None and s["iteration"]:
            self._write_module(self.run_dir / "module")
            self._checkpoint()
        if self.interrupted:  # Ctrl-C: one line, the folder as a resume will find it
            log(reason)
            return None
        log(f"stopped: {reason}")
        log(f"  {s['iteration']} iterations, {s['episodes']} flights, {s['env_steps']} env steps, "
            f"{s['cpu_s'] / 60.0:.1f} CPU-minutes; best evaluation {_best_text(s['best'])}")
        if s["iteration"] == 0:
            return None
        if s["best"] is not None:
            log(f"  next: {self.eval_command(self.run_dir / 'best')} (its evaluation's flights), "
                f"or modpilot ship-module {self.run_dir} OUT --snapshot best")
        return self.run_dir / "module"

    def _iteration(self, log) -> None:
        cfg, s = self.cfg, self.state
        i = s["iteration"]
        beta = cfg.dagger_beta ** i
        student = self._student() if self.mean is not None else None
        plans = []  # (seed, by the teacher, guided steps) per flight, drawn in order: the same for any --workers
        for _ in range(cfg.dagger_episodes):
            seed = int(self.rng.integers(2**31 - 1))
            by_teacher = student is None or self.rng.random() < beta
            plans.append((seed, by_teacher, 0 if by_teacher else self._guided_steps()))
        self._flight_student = student
        flights = fly_all(self, "_fly_planned", plans, cfg.workers, self._check_stop)
        xs, ys, successes, teacher_flights = [], [], 0, 0
        for (_, by_teacher, _), f in zip(plans, flights):
            self._flight_flown(f.x, f.actions, f.rewards, f.last_x, f.terminated, by_teacher)
            xs.append(f.x)
            ys.append(f.labels)
            teacher_flights += by_teacher
            successes += bool(f.info.get("success"))
            s["env_steps"] += len(f.x)
            s["episodes"] += 1
        if cfg.dagger_mirror:  # each state's left-right image, labelled with the mirrored label
            xs += [x * self.mirror for x in xs]
            ys += [y * ACTION_MIRROR for y in ys]
        self.x = np.concatenate([self.x, *xs])
        self.y = np.concatenate([self.y, *ys])
        if self.mean is None:  # fixed from the teacher's first flights
            self.mean = self.x.mean(axis=0)
            self.std = np.maximum(self.x.std(axis=0), STD_FLOOR)
        loss = self._fit()
        s["iteration"] = i + 1
        row = {"iteration": i + 1, "env_steps": s["env_steps"], "episodes": s["episodes"],
               "teacher_flights": teacher_flights, "student_flights": cfg.dagger_episodes - teacher_flights,
               "successes": successes, "samples": len(self.x), "loss": round(loss, 6), "wall_s": round(self._wall_now(), 1)}
        if s["env_steps"] >= s["next_eval"]:
            self._evaluate(log)
            s["next_eval"] = s["env_steps"] + max(1, cfg.eval_every)
        self._append("iterations.csv", ITERATION_FIELDS, {**row, "process_cpu_minutes": round(self._cpu_now() / 60, 2)})
        log(f"iteration {i + 1}: {teacher_flights} teacher / {cfg.dagger_episodes - teacher_flights} student flights, "
            f"{successes} successes, {len(self.x)} samples, loss {loss:.4f}, {self._cpu_now() / 60:.1f} CPU-min, "
            f"best {_best_text(s['best'])}")

    def _evaluate(self, log) -> None:
        s = self.state
        result = self.evaluate()
        result["evaluation"] = len(s["evaluations"]) + 1
        result["process_cpu_minutes"] = round(self._cpu_now() / 60.0, 2)
        # the best: most successes, then fewest crashes (ties at the start of a run are common)
        best = s["best"] is None or (result["success"], -result["crash"]) > (s["best"]["success"], -s["best"]["crash"])
        result["best"] = best
        horizon_s = s.get("jump_start_s", 0.0)
        if horizon_s > 0 and s["best"] is not None and result["success"] >= s["best"]["success"] - JUMP_START_HOLDS:
            s["jump_start_s"] = horizon_s / 2 if horizon_s / 2 >= self.step_s else 0.0  # the student flies more
            log(f"  jump start: the student's evaluation holds, the teacher now guides up to {s['jump_start_s']:g} s")
        reach = s.get("reach", 1.0)
        if reach < 1.0 and s["best"] is not None and result["success"] >= s["best"]["success"] - JUMP_START_HOLDS:
            s["reach"] = min(1.0, round(reach + self.cfg.range_curriculum, 6))  # the family widens
            log(f"  range curriculum: the student's evaluation holds, training flights now draw {s['reach']:.0%} of "
                "the family's difficulty ranges")
        s["evaluations"].append(result)
        self._append("evaluations.csv", EVAL_FIELDS, {**result, "wall_s": round(self._wall_now(), 1),
                                                      "cpu_minutes": result["process_cpu_minutes"]})
        selection = {**result, "cpu_minutes": result["process_cpu_minutes"],
                     "seeds": [EVAL_SEED, EVAL_SEED + result["episodes"] - 1], "missions": list(self.cfg.missions)}
        self._write_module(self.run_dir / "iterates" / f"eval{result['evaluation']}", selection)
        if best:
            s["best"] = {k: result[k] for k in ("evaluation", "env_steps", "success", "crash", "process_cpu_minutes")}
            self._write_module(self.run_dir / "best", selection)
        log(f"  evaluation {result['evaluation']}: {result['success']:.0%} success of {result['episodes']} "
            f"({result['crash']} crash, {result['overtake']} overtake, {result['near_miss']} near miss, "
            f"{result['timeout']} timeout)"
            + ("  -> best/" if best else ""))


def _cut_csv(path: Path, column: str, last: int) -> None:
    """Keep the header and the rows whose ``column`` is at most ``last``."""
    if not path.exists():
        return
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(r for r in rows if int(r[column]) <= last)


def _best_text(best: dict | None) -> str:
    if best is None:
        return "none yet"
    return f"{best['success']:.0%} (evaluation {best['evaluation']}, {best['process_cpu_minutes']} CPU-min)"
