"""The typed configuration of a training run (``modpilot train``), without heavy imports."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from modpilot.companion.missions import load_mission
from modpilot.companion.residual import DEFAULT_SCALE

from .rewards import REWARD_VARIANTS


# What `modpilot train` does for the task's sustained missions unless told otherwise: the
# learner that won the SAC-family measurement (docs/training.md, "Learning per CPU-minute") -- a
# residual module over the classical guidance law, with the task reward and a deterministic
# evaluation every 20k env steps (the best evaluated policy kept in RUN/best/). The paper's
# missions (approach, track) keep the paper's method: plain SAC, reward `finish`.
TASK_DEFAULTS = {
    "approach-hold": {"reward": "task", "residual_over": "baseline/pursuit-approach", "eval_every": 20_000},
    "track-hold": {"reward": "task", "residual_over": "baseline/pursuit-track", "eval_every": 20_000},
}


def mission_defaults(missions: list[str]) -> dict:
    """The defaults for training ``missions``: TASK_DEFAULTS for one sustained mission, else none."""
    if len(missions) != 1:
        return {}
    return dict(TASK_DEFAULTS.get(Path(missions[0]).stem, {}))


def resolve_defaults(missions: list[str], given: dict, own_start: bool = False) -> tuple[dict, dict]:
    """``given`` (reward, residual_over, eval_every: None where the user said nothing) completed:
    the mission's default (TASK_DEFAULTS), else TrainConfig's. ``own_start``: the network starts
    otherwise (--from-scratch, --imitate, --init-from), so no residual base. Returns the values
    and those taken from the mission (to say them)."""
    defaults = mission_defaults(missions)
    if own_start:
        defaults.pop("residual_over", None)
    taken = {k: v for k, v in defaults.items() if given.get(k) is None}
    plain = TrainConfig()
    values = {k: v if v is not None else taken.get(k, getattr(plain, k)) for k, v in given.items()}
    return values, taken


DAGGER = "dagger"  # the learner of learned modules (training.dagger), beside SB3's (training.algorithms)
PPO = "ppo"  # SB3's PPO over N envs at once (training.ppo): on-policy, no replay buffer
# the teacher of a DAgger run: the guidance law of the mission's kind, flying in the module's flight mode
DEFAULT_TEACHERS = {("approach", "manual"): "baseline/pursuit-approach", ("track", "manual"): "baseline/pursuit-track",
                    ("approach", "stabilised"): "baseline/pursuit-approach-stabilised",
                    ("track", "stabilised"): "baseline/pursuit-track-stabilised"}
DAGGER_LEARNING_RATE = 1e-3  # supervised regression: Adam's usual step, not SAC's 3e-4
MAX_WORKERS = 64  # --workers: more processes than flights an evaluation has gain nothing
MAX_DAGGER_EPOCHS = 1000.0  # --dagger-epochs: beyond this a fit of one iteration outlasts its flights by far
DAGGER_EVAL_EVERY = 10_000  # --algo dagger evaluates its student this often unless told (the best iterate is kept)
CURRICULUM_COUNTS = ("condition", "score")  # what makes the curriculum's N grow: the condition, or a score >= R_s

# A resume compares the run's saved config with the one given, apart from these: the budget (a total over the
# run, raised to continue it), the override itself, and what the SAC runner adds to config.json.
RESUME_FREE = ("env_steps", "episodes", "wall_minutes", "cpu_minutes", "stop_at", "override", "missions_sha256",
               "workers", "worker_backend", "ray_address")  # the same flights in any number of processes, anywhere
# What even --override cannot change: the networks' shapes and inputs, the learner, what it flies and over what.
RESUME_FIXED = ("algo", "aircraft", "missions", "net_arch", "features", "flight_mode", "residual_over",
                "residual_scale", "envs", "ppo", "scenario")
# SB3's hyperparameters live in the saved model (model.zip) that a resume loads: fixed in a SAC run
SAC_MODEL_FIELDS = ("learning_rate", "batch_size", "buffer_size", "learning_starts", "gamma", "tau", "train_freq",
                    "gradient_steps", "ent_coef")


def resume_changes(run: object, saved: dict, given: dict, override: bool) -> list[str]:
    """The fields ``given`` changes in a run's ``saved`` config (``field: old -> new``, every one named).

    Refused (ValueError) unless ``override``; with it, refused still for RESUME_FIXED, for SB3's
    SAC_MODEL_FIELDS in a SAC run, and for DAgger's ``sac_weight`` turned on or off (the critics exist or
    not). A config saved before a field existed ran
    with that field's default."""
    saved = {**{k: v for k, v in asdict(TrainConfig()).items() if k not in saved}, **saved}
    names = sorted(k for k in set(saved) | set(given) if k not in RESUME_FREE and saved.get(k) != given.get(k))
    changes = [f"{k}: {saved.get(k)!r} -> {given.get(k)!r}" for k in names]
    if not names:
        return []
    sac = given.get("algo") != DAGGER
    fixed = [k for k in names if k in RESUME_FIXED or (sac and k in SAC_MODEL_FIELDS)
             or (k == "sac_weight" and not (saved.get(k) and given.get(k)))]
    if fixed:
        raise ValueError(f"{run} holds a run with another config: {', '.join(changes)}; "
                         f"{', '.join(fixed)} cannot change within a run, not even with --override: resume with the "
                         "same, or choose another --run-dir")
    if not override:
        raise ValueError(f"{run} holds a run with another config: {', '.join(changes)}; resume with the same "
                         "options, give --override to continue the run with the new values, or choose another "
                         "--run-dir")
    return changes


# How a module is judged by `modpilot eval` and in a shipped module's eval.json (training.evaluate,
# training.ship): here, without their imports, so that the command line shows them as its defaults.
EVAL_EPISODES = 100  # flights
EVAL_SEED = 10_000  # episode i flies seed EVAL_SEED + i
DEFAULT_NOISE_SCALE = 10.0  # the start noise of Table 4 x 10 (e.g. u +-20 ft/s, altitude +-50 ft)
SNAPSHOTS = ("module", "best")  # what ships: RUN/module, the run's last state; RUN/best, its best evaluation
ITERATE_SNAPSHOT = "iterates/eval{n}"  # and a DAgger run's evaluated iterate N (RUN/iterates/evalN)


@dataclass
class PpoSettings:
    """``--algo ppo``'s own hyperparameters (SB3's PPO; chosen by measurement: docs/training.md), the
    ``ppo`` section of a run's config.json. The common ones (learning_rate, gamma, net_arch) are
    TrainConfig's."""

    n_steps: int = 256  # env steps per env per rollout (a rollout is n_steps x envs: 4,096 at 16 envs)
    batch_size: int = 1024  # minibatch of the update
    n_epochs: int = 5  # passes over each rollout
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -1.0  # the Gaussian's log-std at the start (SB3's 0 is std 1: most of the box)
    # fine-tuning a learned student (--init-from a learned module: training.finetune)
    critic_warmup_steps: int = 0  # env steps at the start in which only the critic learns (the actor held)
    anchor_weight: float = 0.0  # the weight of the squared drift from the initial student's action ...
    anchor_half_life_steps: int = 500_000  # ... halved every this many env steps after the warm-up
    critic_learning_rate: float = 0.0  # the critic's own Adam step (0: --learning-rate, the actor's)

    def validate(self, envs: int) -> None:
        whole = {"n_steps": self.n_steps, "batch_size": self.batch_size, "n_epochs": self.n_epochs,
                 "anchor_half_life_steps": self.anchor_half_life_steps}
        for name, value in whole.items():
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"ppo.{name}={value!r}: expected a whole number >= 1")
        if self.n_steps * envs < 2:
            raise ValueError(f"ppo.n_steps x envs = {self.n_steps * envs}: a rollout needs at least 2 env steps")
        if self.batch_size > self.n_steps * envs:
            raise ValueError(f"ppo.batch_size={self.batch_size}: more than a rollout's {self.n_steps * envs} env steps "
                             f"(n_steps {self.n_steps} x envs {envs})")
        if isinstance(self.critic_warmup_steps, bool) or not isinstance(self.critic_warmup_steps, int) \
                or self.critic_warmup_steps < 0:
            raise ValueError(f"ppo.critic_warmup_steps={self.critic_warmup_steps!r}: expected env steps >= 0")
        for name in ("gae_lambda", "clip_range", "ent_coef", "vf_coef", "max_grad_norm", "log_std_init",
                     "anchor_weight", "critic_learning_rate"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"ppo.{name}={value!r}: expected a finite number")
        if self.anchor_weight < 0:
            raise ValueError(f"ppo.anchor_weight={self.anchor_weight!r}: expected >= 0 (0: no anchor); a negative "
                             "weight would push the actor away from the student")
        if self.critic_learning_rate < 0:
            raise ValueError(f"ppo.critic_learning_rate={self.critic_learning_rate!r}: expected >= 0 (0: the actor's)")
        if not 0.0 <= self.gae_lambda <= 1.0 or self.clip_range <= 0 or min(self.ent_coef, self.vf_coef) < 0:
            raise ValueError(f"ppo: gae_lambda={self.gae_lambda!r} in [0, 1], clip_range={self.clip_range!r} > 0, "
                             f"ent_coef={self.ent_coef!r} and vf_coef={self.vf_coef!r} >= 0 expected")


@dataclass
class TrainConfig:
    """Everything that defines a training run (saved as ``config.json``)."""

    algo: str = "sac"  # the learner (training.algorithms): sac, tqc, crossq, sbx-sac, sbx-crossq
    aircraft: str = "uav_type1"
    missions: list[str] = field(default_factory=lambda: ["track"])  # one, or a sequence
    run_dir: str = "~/modpilot-runs/module"
    seed: int = 0
    env_steps: int | None = 200_000  # budget in env steps ...
    episodes: int | None = None  # ... or in episodes (whichever is given; episodes wins)
    wall_minutes: float | None = None  # and/or stop after this much wall-clock time
    cpu_minutes: float | None = None  # and/or after this much CPU time of the run's process (user + system)
    reward: str = "finish"  # "paper" or "finish" (training.rewards)
    curriculum: bool = True  # Algorithm 2
    curriculum_counts: str = "condition"  # what makes N grow: "condition" or "score" (>= R_s)
    init_from: str | None = None  # a module folder: transfer its weights (Experiment 2)
    net_arch: list[int] = field(default_factory=lambda: [256, 256])
    learning_rate: float = 3e-4
    batch_size: int = 256
    buffer_size: int = 300_000  # saved whole with every checkpoint (~240 MB at 100 inputs)
    learning_starts: int = 2_000
    train_freq: int = 4
    gradient_steps: int = 1
    gamma: float = 0.99
    tau: float = 0.005
    checkpoint_every: int = 20_000  # env steps
    torch_threads: int = 1
    eval_every: int = 0  # env steps between deterministic evaluations (training.eval_callback); 0 = none
    eval_episodes: int = 50  # fixed seeds of the run's scenario family per evaluation
    stop_at: float | None = None  # stop once an evaluation's success reaches this share
    imitate: str | None = None  # a (guidance) module to learn from first (training.imitation)
    demo_episodes: int = 40  # flights of the imitated module: behaviour cloning and the replay buffer
    critic_warmup_steps: int = 5000  # gradient steps on the teacher's flights with the actor held still
    ent_coef: str = "auto"  # SAC's entropy coefficient ("auto", "auto_0.05", or a number)
    residual_over: str | None = None  # a base module: learn a correction to its command (companion.residual)
    residual_scale: list[float] = field(default_factory=lambda: list(DEFAULT_SCALE))  # s_x, s_y, tau, rho
    sensor_mix: bool = False  # train on telemetry drawn per episode: perfect, 1-3 steps late, noisy (training.sensing)
    # --algo dagger (training.dagger): a learned module imitating a teacher on the states it visits itself
    teacher: str | None = None  # the module that labels (default: the guidance law of the mission's kind)
    dagger_episodes: int = 10  # flights per DAgger iteration
    dagger_beta: float = 0.5  # the teacher flies a flight with probability beta ** iteration (iteration 0: always)
    dagger_gradient_steps: int = 3000  # supervised steps per iteration (warm-started from the last network)
    dagger_epochs: float = 0.0  # at least this many passes over the aggregated data per iteration (0: the steps alone)
    dagger_mirror: bool = False  # add the left-right mirror image of every labelled state (companion.features.LATERAL)
    teacher_tracking_s: float | None = None  # the teacher's anti-windup time constant on a student's flight (None: at once)
    features: str = "ego-v2"  # the learned module's input (companion.features)
    flight_mode: str = "manual"  # the vehicle mode the learned module flies in (companion.contract.FLIGHT_MODES)
    link: list[str] | None = None  # link families (sitl.link_spec files or JSON), one drawn per flight (training.sensing.LinkMix)
    privileged_teacher: bool = False  # the teacher labels from the true state, the student sees the link (--link)
    scenario: str | None = None  # the family training and evaluations draw from (name or file; None: the mission's)
    jump_start_s: float = 0.0  # the teacher flies the first U(0, H) s of a student's flight (H halved as evals hold)
    sac_weight: float = 0.0  # > 0: DAgger + SAC's critics and this weight of its actor term (training.dagger_sac)
    action_repeat: int = 1  # the student decides every N agent steps and holds its action (the decision period)
    range_curriculum: float = 0.0  # > 0: training flights draw this share of the family's difficulty ranges at first
    override: bool = False  # a resume may change the config (resume_changes); not part of the run's identity
    workers: int = 1  # processes: DAgger's flights and evaluations; PPO's and SAC's envs (the same flights in any number)
    envs: int = 1  # PPO and SAC: envs stepped together (training.vector), in `workers` processes
    worker_backend: str = "local"  # --algo ppo: the workers are processes here ("local") or Ray actors ("ray")
    ray_address: str | None = None  # worker_backend "ray": the cluster to join (None: a private one here)
    ppo: PpoSettings = field(default_factory=PpoSettings)  # --algo ppo's own section

    @property
    def kind(self) -> str:
        """The module kind this run makes (companion.kinds): "learned" (--algo dagger), "residual"
        (a correction over residual_over) or "sac" (a trained actor: SAC's, PPO's, ...)."""
        if self.algo == DAGGER or self.fine_tunes_student:
            return "learned"
        return "residual" if self.residual_over else "sac"

    @property
    def fine_tunes_student(self) -> bool:
        """--algo ppo --init-from a learned module: PPO fine-tunes its network over its features
        (training.finetune)."""
        if self.algo != PPO or not self.init_from:
            return False
        from modpilot.companion.contract import read_contract, resolve_module

        folder = Path(self.init_from).expanduser()
        return read_contract(folder if folder.exists() else resolve_module(self.init_from)).kind == "learned"

    def validate(self) -> None:
        from .algorithms import ALGOS

        if self.algo not in ALGOS + (DAGGER,):
            raise ValueError(f"algo={self.algo!r}: expected one of {ALGOS + (DAGGER,)}")
        if isinstance(self.ppo, dict):  # read back from a config.json
            self.ppo = PpoSettings(**self.ppo)
        if self.algo == DAGGER:
            self._validate_dagger()
        elif self.algo == PPO:
            self._validate_ppo()
        else:
            self._validate_off_policy()
        if self.reward not in REWARD_VARIANTS:
            raise ValueError(f"reward={self.reward!r}: expected one of {REWARD_VARIANTS}")
        if self.curriculum_counts not in CURRICULUM_COUNTS:
            raise ValueError(f"curriculum_counts={self.curriculum_counts!r}: expected 'condition' or 'score'")
        for name in ("wall_minutes", "cpu_minutes"):
            if getattr(self, name) is not None and getattr(self, name) <= 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: expected minutes > 0")
        if not self.env_steps and not self.episodes:
            raise ValueError("give a budget: env_steps or episodes")
        for m in self.missions:
            load_mission(m)  # unknown mission names fail here, before anything is written
        if self.eval_every < 0 or self.eval_episodes <= 0:
            raise ValueError(f"eval_every={self.eval_every!r}, eval_episodes={self.eval_episodes!r}: expected "
                             ">= 0 and > 0")
        if self.stop_at is not None and not (0.0 < self.stop_at <= 1.0):
            raise ValueError(f"stop_at={self.stop_at!r}: expected a success share in (0, 1]")
        if self.stop_at is not None and not self.eval_every:
            raise ValueError("stop_at needs evaluations: give eval_every (env steps) too")
        for name in ("init_from", "residual_over", "imitate"):  # a shipped module by name: its folder
            value = getattr(self, name)
            if value and not Path(value).expanduser().exists():
                from modpilot.companion.contract import resolve_module

                try:
                    setattr(self, name, str(resolve_module(value)))
                except ValueError:
                    pass  # not a shipped module either: the check of that option says so
        if self.residual_over and self.imitate:
            raise ValueError("residual_over and imitate: a residual starts from its base already; choose one")
        if self.imitate and self.init_from:
            raise ValueError("imitate and init_from both set the first weights: choose one")

    def _validate_off_policy(self) -> None:
        """SB3's off-policy learners (sac, tqc, ...): one env, or ``envs`` of them in ``workers`` processes."""
        from .vector import check_envs

        if (self.link is not None or self.privileged_teacher or self.scenario is not None or self.sac_weight
                or self.action_repeat != 1 or self.range_curriculum):
            raise ValueError("link / privileged_teacher / scenario / sac_weight / action_repeat / "
                             "range_curriculum: --algo dagger only "
                             "(SAC trains on --sensor-mix, over the mission's own family, deciding every step)")
        check_envs(self.envs, self.workers)
        if self.envs > 1 and self.curriculum:
            raise ValueError(f"envs={self.envs}: N envs at once train without Algorithm 2's curriculum (its "
                             "counter would live in each env): give --no-curriculum, or --envs 1")
        if self.envs > 1 and self.imitate:
            raise ValueError(f"envs={self.envs}: --imitate fills a one-env replay buffer with the teacher's "
                             "flights: give --envs 1")

    def _validate_ppo(self) -> None:
        from modpilot.companion.contract import FLIGHT_MODES

        from .vector import check_envs

        from .vector import BACKENDS

        if self.worker_backend not in BACKENDS:
            raise ValueError(f"worker_backend={self.worker_backend!r}: expected one of {BACKENDS}")
        if self.worker_backend == "local":  # a cluster's cores are counted when it is joined
            check_envs(self.envs, self.workers)
        elif self.workers < 2:
            raise ValueError("worker_backend 'ray' with workers=1: give --workers N (Ray actors, one CPU each)")
        self.ppo.validate(self.envs)
        if self.flight_mode not in FLIGHT_MODES:
            raise ValueError(f"flight_mode={self.flight_mode!r}: expected one of {FLIGHT_MODES}")
        if self.curriculum:
            raise ValueError("--algo ppo trains over the scenario family's own draws, without Algorithm 2's "
                             "curriculum (its counter would live in each worker): give --no-curriculum")
        for name in ("imitate", "link", "teacher"):
            if getattr(self, name):
                raise ValueError(f"{name}: not an option of --algo ppo (a plain actor over the observation, a "
                                 "residual over --residual-over, or --init-from a PPO module or a learned student "
                                 "to fine-tune)")
        if self.residual_over and self.init_from:
            raise ValueError("residual_over and init_from: a residual starts at its base (a zero correction); "
                             "choose one")
        if self.privileged_teacher or self.sac_weight or self.action_repeat != 1 or self.range_curriculum:
            raise ValueError("privileged_teacher / sac_weight / action_repeat / range_curriculum: --algo dagger only")
        if self.scenario is not None:
            from modpilot.sitl.scenario import load_scenario

            load_scenario(self.scenario)  # an unknown name or a bad file: now, before anything is written
        if self.init_from:
            from modpilot.companion.contract import read_contract, resolve_module

            if not Path(self.init_from).expanduser().exists():
                self.init_from = str(resolve_module(self.init_from))  # a shipped module by name
            source = read_contract(Path(self.init_from).expanduser())
            if source.kind == "learned":  # a student to fine-tune (training.finetune)
                self._validate_student(source)
            elif source.algo != PPO:
                raise ValueError(f"init_from={self.init_from!r}: a {source.algo!r} module; --algo ppo starts from "
                                 "a PPO module's weights (RUN/module or RUN/best of a PPO run) or fine-tunes a "
                                 "learned module (a DAgger student)")
        if (self.ppo.critic_warmup_steps or self.ppo.anchor_weight or self.ppo.critic_learning_rate) \
                and not self.fine_tunes_student:
            raise ValueError("ppo.critic_warmup_steps / ppo.anchor_weight / ppo.critic_learning_rate: for "
                             "fine-tuning a learned student (--init-from a learned module)")

    def _validate_student(self, source) -> None:
        """A student PPO can fine-tune: one network, this run's aircraft, mission and flight mode."""
        where = f"init_from={self.init_from!r}"
        if source.aircraft != self.aircraft:
            raise ValueError(f"{where}: a module of {source.aircraft}, this run trains {self.aircraft}")
        if [Path(m).stem for m in source.missions] != [Path(m).stem for m in self.missions]:
            raise ValueError(f"{where}: a module of mission(s) {source.missions}, this run trains {self.missions}")
        if source.flight_mode != self.flight_mode:
            raise ValueError(f"{where}: flies in the {source.flight_mode} mode, this run in {self.flight_mode} "
                             f"(give --flight-mode {source.flight_mode})")
        if source.action_repeat != 1:
            raise ValueError(f"{where}: decides every {source.action_repeat} agent steps; PPO decides every step")
        self.features = source.features

    def _validate_dagger(self) -> None:  # noqa: C901 -- one check per option
        from modpilot.companion.contract import FLIGHT_MODES
        from modpilot.companion.features import FEATURE_SETS

        if len(self.missions) != 1:
            raise ValueError(f"--algo dagger trains one module for one mission, got {self.missions}")
        if self.features not in FEATURE_SETS:
            raise ValueError(f"features={self.features!r}: expected one of {sorted(FEATURE_SETS)}")
        if self.flight_mode not in FLIGHT_MODES:
            raise ValueError(f"flight_mode={self.flight_mode!r}: expected one of {FLIGHT_MODES}")
        if self.dagger_episodes <= 0 or self.dagger_gradient_steps <= 0 or not (0.0 <= self.dagger_beta <= 1.0):
            raise ValueError(f"dagger_episodes={self.dagger_episodes!r}, dagger_gradient_steps="
                             f"{self.dagger_gradient_steps!r}, dagger_beta={self.dagger_beta!r}: expected > 0, > 0 "
                             "and in [0, 1]")
        if not (math.isfinite(self.jump_start_s) and self.jump_start_s >= 0.0):
            raise ValueError(f"jump_start_s={self.jump_start_s!r}: expected seconds >= 0 (0: no guide)")
        if not (math.isfinite(self.sac_weight) and self.sac_weight >= 0.0):
            raise ValueError(f"sac_weight={self.sac_weight!r}: expected >= 0 (0: DAgger alone)")
        if not (math.isfinite(self.range_curriculum) and 0.0 <= self.range_curriculum <= 1.0):
            raise ValueError(f"range_curriculum={self.range_curriculum!r}: expected a share 0 < R <= 1 of the family's "
                             "difficulty ranges (0: no curriculum, the whole family from the start)")
        if isinstance(self.action_repeat, bool) or not isinstance(self.action_repeat, int) or self.action_repeat < 1:
            raise ValueError(f"action_repeat={self.action_repeat!r}: expected a whole number of agent steps >= 1")
        if self.envs != 1:
            raise ValueError(f"envs={self.envs!r}: DAgger flies whole flights, each iteration's spread over --workers "
                             "processes (--workers N flies N at once); --envs is PPO's and SAC's")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or not 1 <= self.workers <= MAX_WORKERS:
            raise ValueError(f"workers={self.workers!r}: expected a whole number of processes, 1 to {MAX_WORKERS}")
        if self.workers > 1 and self.sac_weight:
            raise ValueError("workers > 1 with sac_weight: the exploring student draws its noise from the run's one "
                             "torch generator, which worker processes would each copy; fly --sac-weight runs with "
                             "--workers 1")
        if not (math.isfinite(self.dagger_epochs) and 0.0 <= self.dagger_epochs <= MAX_DAGGER_EPOCHS):
            raise ValueError(f"dagger_epochs={self.dagger_epochs!r}: expected 0 (the steps alone) to "
                             f"{MAX_DAGGER_EPOCHS:g} passes over the data per iteration")
        if self.link is not None:
            if self.sensor_mix:
                raise ValueError("link and sensor_mix both draw the student's telemetry: choose one")
            from .sensing import load_links

            load_links(self.link)  # a bad file or field: now, before anything is written
        if self.scenario is not None:
            from modpilot.sitl.scenario import load_scenario

            load_scenario(self.scenario)  # an unknown name or a bad file: now, before anything is written
        if self.privileged_teacher and self.link is None and not self.sensor_mix:
            raise ValueError("privileged_teacher: the teacher sees the true state where the student's telemetry is "
                             "degraded; give link (or sensor_mix) too")
        if self.teacher is None:
            self.teacher = DEFAULT_TEACHERS[load_mission(self.missions[0]).kind, self.flight_mode]
        from modpilot.companion.contract import resolve_module

        # absolute, so a resume that names the same teacher by another path (relative, ~) is the same run
        self.teacher = str(resolve_module(self.teacher).resolve())

