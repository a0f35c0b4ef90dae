"""Evaluate a pilot -- a module, a chain of modules, a baseline -- deterministically on seeded flights.

A chain of single-mission modules (Module #1 -> Module #2) is flown by the companion's
``ModularPilot`` itself (its mission sequence, handover and observation history: the code
that flies the vehicle), the env judging the true flight. A module trained on a combined
mission (the single network of Experiment 3-2) flies every phase itself.

Anything flies on anything: ``scenario=`` flies the pilot over another scenario (a
family, a suite condition), ``missions=`` judges it by other missions (default: the ones
its modules were trained on; a sustained variant such as ``track-hold`` judges a module
trained on ``track``), ``aircraft=`` flies it on another UAV, ``sensor=`` gives it degraded
telemetry (a ``LinkModel``, a ``LinkFamily`` drawn per episode, or a ``SensorModel``:
``training.sensing``), ``after_success_s`` keeps it flying after the success to see whether
the condition holds.

Each phase's pilot flies in the flight mode of its contract (``flight_mode``: "manual" or
"stabilised"), set on the env when the flight starts and at each handover to a pilot of
another mode, as the companion sets it on the vehicle.

Every episode runs in a fresh environment with seed ``seed + i``, so each result depends
on its own seed only (bit-for-bit reproducible, whatever was evaluated before, in
whatever process).
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from modpilot.companion.contract import Contract
from modpilot.companion.missions import REASONS, Mission, load_mission
from modpilot.companion.modules import ModularPilot, ModuleSpec, flight_mode_of
from modpilot.companion.policy import load_pilot
from modpilot.mavlink_defs.manual_control import StickCommand
from modpilot.sitl import Scenario

from .config import DEFAULT_NOISE_SCALE, EVAL_EPISODES
from .env import MissionEnv
from .modules import ModuleError
from .rewards import REWARD_VARIANTS
from .sensing import Given

ROW_METRICS = ("time_to_success_s", "stick_rate_per_s", "fuel_used_kg", "dz_m", "hold_share",
               "closest_after_success_m", "after_reason")


@dataclass
class EvalReport:
    modules: list[str]
    aircraft: str
    missions: list[str]
    episodes: int
    seed: int
    noise_scale: float
    alt_offset_ft: float
    min_score: float
    max_score: float
    mean_score: float
    success_rate: float  # condition-based: the episode ended by the final success condition
    score_success_rate: float  # score-based: episode score >= R_s (summed over the missions)
    reasons: dict[str, int]
    handover_rate: float
    mean_final_distance_km: float
    scenario: str = ""
    rows: list[dict] = field(default_factory=list)
    trajectories: list[list[dict]] = field(default_factory=list, repr=False)

    def to_dict(self, with_rows: bool = True) -> dict:
        d = asdict(self)
        d.pop("trajectories")
        d = json_safe(d)
        if not with_rows:
            d.pop("rows")
        return d


def json_safe(value):
    """NaN (no success, no handover in a one-mission flight) becomes null: JSON has no NaN."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    return value


def pilot_kinds(contract: Contract) -> list[str]:
    """The mission kinds a pilot was made for, in order (``approach``, ``track``)."""
    return [load_mission(m).kind for m in contract.missions]


def phase_pilots(pilots: Sequence, missions: Sequence[Mission]) -> list:
    """Which pilot flies each mission: one per mission, or one pilot for all of them."""
    if len(pilots) == len(missions):
        return list(pilots)
    if len(pilots) == 1:
        return [pilots[0]] * len(missions)
    raise ModuleError(f"{len(pilots)} modules cannot fly {len(missions)} missions "
                      f"({[m.name for m in missions]}): give one module per mission, or one for all")


class FlightInterrupted(Exception):
    """``fly_episode(stop=...)``: the caller asked to stop mid-flight (Ctrl-C during a training's evaluation)."""


def fly_episode(env: MissionEnv, pilots: Sequence, seed: int, stop: Callable[[], bool] | None = None) -> dict:
    """One deterministic flight of ``pilots`` (one per mission phase) in ``env``: its result row.

    A chain of modules (distinct pilots per phase) is flown by the companion's own
    :class:`~companion.modules.ModularPilot`: it sees the env's telemetry (``env.seen``),
    keeps its own observation history, judges its own handover and sends its stick -- what
    is evaluated is what flies the vehicle. The env stays the referee, on the true state.
    One pilot for every phase (a module trained on a combined mission) flies the env's
    observation. Each pilot flies in its contract's flight mode (``_fly_in``). ``stop`` is asked
    before every agent step; when it says True the flight ends with :class:`FlightInterrupted`.
    """
    obs, info = env.reset(seed=seed)
    _fly_in(env, pilots[0])
    trim = env.world.trim.throttle_norm if env.world.trim else None
    chain = len({id(p) for p in pilots}) > 1
    if chain:
        specs = [ModuleSpec(getattr(p, "name", f"module{i + 1}"), Path(str(getattr(p, "path", ""))), m)
                 for i, (p, m) in enumerate(zip(pilots, env.missions))]
        modular = ModularPilot(specs, list(pilots), fly_on_after_success=env.after_success_steps > 0,
                               trim_throttle=trim)
        reference = env.flight_reference
    else:
        pilots[0].reset(trim_throttle=trim)
    handed_over = False
    stick = None
    while True:
        if stop is not None and stop():
            raise FlightInterrupted(f"flight of seed {seed} stopped at step {env.steps}")
        if chain:
            command, _ = modular.decide(*env.seen, *reference)
            _fly_in(env, modular.policies[modular.active])  # the pilot's own handover: its next module's mode
            # the pilot has ended its mission where the referee has not (noisy telemetry):
            # the vehicle's failsafe flies wings level at the last throttle (sitl.vehicle)
            stick = command if command is not None else StickCommand(0.0, 0.0, 0.0, stick.throttle_norm if stick
                                                                     else (trim or 0.7))
            action = stick
        else:
            action = pilots[env.phase].act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        handed_over = handed_over or bool(info.get("handover"))
        if info.get("handover") and not chain:
            # bumpless: the next pilot knows the throttle the last one held
            pilots[env.phase].reset(trim_throttle=trim, held_throttle=float(np.clip(action[2], 0.0, 1.0)))
            _fly_in(env, pilots[env.phase])
        if terminated or truncated:
            break
    row = {"seed": seed, "score": info["score"], "reason": info["reason"],
           "success": info["success"], "score_success": info["score_success"],
           "phase": info["phase"], "handover": handed_over or info["phase"] > 0,
           "steps": info["steps"], "D_km": info["D_km"], "AA_deg": info["AA_deg"],
           "HCA_deg": info["HCA_deg"]}
    if chain:
        row["pilot_handovers"] = modular.handovers  # the pilot's own judge, on what it saw
    row.update({k: info.get(k) for k in ROW_METRICS})
    row["drawn"] = info.get("drawn", {})
    return row


def _fly_in(env: MissionEnv, pilot) -> None:
    """Fly the next steps in ``pilot``'s flight mode (a change restarts the inner loops; the same mode
    is left alone); a pilot without a contract flies in the env's own mode."""
    mode = flight_mode_of(pilot)
    if mode is not None and mode != env.world.flight_mode:
        env.set_flight_mode(mode)


def load_pilots(modules: Sequence[str | Path], aircraft: str | None = None) -> list:
    """Module folders (SAC or guidance) as pilots; ``aircraft`` flies them on another UAV."""
    if not modules:
        raise ModuleError("evaluate needs at least one module folder")
    pilots = [load_pilot(m) for m in modules]
    made_for = {p.contract.aircraft for p in pilots} - {"any"}
    if len(made_for) > 1 and aircraft is None:  # with aircraft= the user says which UAV they all fly
        raise ModuleError(f"modules of a chain made for different aircraft ({sorted(made_for)}): say which "
                          "UAV to fly them on (--aircraft)")
    return pilots


def default_aircraft(pilots: Sequence) -> str:
    made_for = {p.contract.aircraft for p in pilots} - {"any"}
    return made_for.pop() if made_for else "uav_type1"


def evaluate(modules: Sequence[str | Path], episodes: int = EVAL_EPISODES, seed: int = 0,
             noise_scale: float = DEFAULT_NOISE_SCALE, alt_offset_ft: float = 0.0,
             record: bool = False, reward: str | None = None, on_episode=None, *,
             pilots: Sequence | None = None, missions: Sequence[str | Mission] | None = None,
             scenario: str | Scenario | None = None, aircraft: str | None = None,
             sensor: Given | None = None, after_success_s: float = 0.0) -> EvalReport:
    """Fly ``modules`` (or ready ``pilots``) on ``episodes`` seeded flights and report.

    ``on_episode(row)`` is called after each episode (progress display).
    """
    if episodes <= 0:
        raise ValueError(f"episodes={episodes!r}: expected a positive count")
    pilots = list(pilots) if pilots is not None else load_pilots(modules, aircraft)
    names = [str(m) for m in modules] if modules else [p.name for p in pilots]
    if missions is None:
        missions = [m for p in _distinct(pilots) for m in p.contract.missions]
    missions = [m if isinstance(m, Mission) else load_mission(m) for m in missions]
    per_phase = phase_pilots(pilots, missions)
    aircraft = aircraft or default_aircraft(pilots)
    # the score uses the reward the last trained module learned with (a guidance law has none)
    reward = reward or next((p.contract.reward for p in reversed(pilots) if p.contract.reward in REWARD_VARIANTS),
                            "finish")
    rows, trajectories = [], []
    for i in range(episodes):
        env = MissionEnv(aircraft, missions, reward=reward, noise_scale=noise_scale,
                         alt_offset_ft=alt_offset_ft, record=record, scenario=scenario, sensor=sensor,
                         after_success_s=after_success_s,
                         reference="mission" if len(_distinct(pilots)) > 1 else "flight")  # a chain: as the companion
        row = {"episode": i, **fly_episode(env, per_phase, seed + i)}
        rows.append(row)
        if record:
            trajectories.append(env.trajectory)
        scenario_name = env.world.scenario.name
        env.close()
        if on_episode is not None:
            on_episode(row)
    scores = np.array([r["score"] for r in rows])
    reasons = Counter(r["reason"] for r in rows)
    return EvalReport(
        modules=names, aircraft=aircraft, missions=[m.name for m in missions],
        episodes=episodes, seed=seed, noise_scale=noise_scale, alt_offset_ft=alt_offset_ft,
        min_score=float(scores.min()), max_score=float(scores.max()), mean_score=float(scores.mean()),
        success_rate=sum(r["success"] for r in rows) / episodes,
        score_success_rate=sum(r["score_success"] for r in rows) / episodes,
        reasons={k: reasons.get(k, 0) for k in REASONS},
        handover_rate=sum(r["handover"] for r in rows) / episodes if len(missions) > 1 else math.nan,
        mean_final_distance_km=float(np.mean([r["D_km"] for r in rows])),
        scenario=scenario_name, rows=rows, trajectories=trajectories,
    )


def _distinct(pilots: Sequence) -> list:
    seen, out = set(), []
    for p in pilots:
        if id(p) not in seen:
            seen.add(id(p))
            out.append(p)
    return out
