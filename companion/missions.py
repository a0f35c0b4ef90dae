"""Missions: success and failure conditions (paper Eq. 5-8 and 11-14) and their parameters.

A mission is a TOML file (``companion/missions/*.toml`` ship; a user may copy one and
pass its path). Both the companion (to detect mission end and hand over) and training
(for terminations, rewards and the curriculum) read the same file through this module.

Values are written in the paper's units and converted on load by their name's suffix:
``*_deg`` -> ``*_rad``, ``*_km`` -> ``*_m``; everything else is kept as written.

Beyond the paper (the sustained variants ``approach-hold`` and ``track-hold``), a mission
file may ask for more than Eq. 5 / Eq. 11 (every field optional, the paper's files use none):

* ``[success] hold_s``: the condition must hold *continuously* for this long (0 = the first
  step it holds, as in the paper). A transient that meets Eq. 11 pitched 27 deg up and
  slower than the target then does not count.
* ``[success] altitude_difference_max_m`` (track) / ``hca_max_deg`` (either kind): also
  |d^z| and HCA within these. HCA < 20 deg is what makes an approach from beside or ahead
  of the target arrive *behind* it: Eq. 5 alone is met head-on.
* ``[failure] separation_min_m``: passing closer than this to the target, at any time,
  is a ``near_miss`` failure (tracking another aircraft that closely is one).
* ``[failure] overtake_within_km``: the overtake of Eq. 7 / 13 counts only within this
  range. The paper's starts are behind the target, where AA > 90 deg means the UAV has
  passed it; a start beside or ahead of the target has AA > 90 deg from the first step,
  so there an overtake is *passing it* in front or abeam within a few km.

The state these need across steps (how long the condition has held) lives in
:class:`MissionJudge`, one per flown mission; the training env and the companion's
:class:`~companion.modules.ModularPilot` both judge through it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from modpilot.datafiles import named_toml, read_toml, toml_names

from .geometry import Geometry, wrap_pi

MISSION_DIR = Path(__file__).resolve().parent / "missions"
KINDS = ("approach", "track")

SUCCESS, CRASH, OVERTAKE, NEAR_MISS, TIMEOUT = "success", "crash", "overtake", "near_miss", "timeout"
REASONS = (SUCCESS, CRASH, OVERTAKE, NEAR_MISS, TIMEOUT)
FAILURES = (CRASH, OVERTAKE, NEAR_MISS, TIMEOUT)

# The reward parameters each kind needs (after unit conversion).
_STEP_REWARD_KEYS = {
    "approach": ("los_altitude_weight", "los_altitude_sigma_m", "los_heading_weight",
                 "los_heading_sigma_rad", "close_weight_per_km"),
    "track": ("los_pitch_weight", "los_pitch_sigma_rad", "los_heading_weight", "los_heading_sigma_rad",
              "close_weight_per_km", "zone_aspect_angle_max_rad", "zone_hca_max_rad", "zone_distance_m",
              "zone_aa_offset_rad", "zone_aa_scale_rad"),
}
_SUCCESS_KEYS = {
    "approach": ("distance_m", "altitude_diff_max_m", "heading_error_max_rad", "pitch_max_rad"),
    "track": ("distance_m", "aspect_angle_max_rad", "heading_error_max_rad"),
}
# Optional beyond the paper: the sustained variants (module docstring).
_OPTIONAL_SUCCESS_KEYS = ("hold_s", "altitude_difference_max_m", "hca_max_rad")
_OPTIONAL_FAILURE_KEYS = ("separation_min_m", "overtake_within_m")
# Task reward parameters (training.rewards, variant "task"): optional, kind-specific.
_TASK_REWARD_KEYS = {
    "approach": ("close_weight_per_km", "aim_distance_m", "alignment_weight", "alignment_sigma_rad",
                 "alignment_distance_m"),
    "track": ("range_weight_per_km", "desired_range_m", "altitude_weight", "altitude_sigma_m"),
}
# Success reward parameters (training.rewards, variant "success"): optional, kind-specific.
_SUCCESS_REWARD_KEYS = {
    "approach": ("hold_weight", "success_bonus", "failure_penalty", "inner_share", "distance_weight_per_km", "aim_distance_m",
                 "heading_weight_per_rad", "hca_weight_per_rad", "altitude_weight_per_km", "pitch_weight_per_rad"),
    "track": ("hold_weight", "success_bonus", "failure_penalty", "inner_share", "distance_weight_per_km", "near_margin_m",
              "near_weight_per_km", "heading_weight_per_rad", "aspect_weight_per_rad", "altitude_weight_per_km"),
}


class MissionError(ValueError):
    """A mission name that does not exist, or a mission file with a bad field."""


@dataclass(frozen=True)
class Curriculum:
    """Algorithm 2's parameters (Table 4), in SI units."""

    success_score: float  # R_s
    zone_start_m: float  # T at the start
    zone_step_m: float  # delta
    goal_m: float  # G: the mission's own success distance


@dataclass(frozen=True)
class Mission:
    name: str
    kind: str
    description: str
    scenario: str
    agent_step_s: float
    timeout_steps: int
    success: dict[str, float]
    crash_altitude_m: float
    overtake_aspect_angle_rad: float
    episode_rewards: dict[str, float]
    step_rewards: dict[str, float]
    curriculum: Curriculum
    variant_step_rewards: dict[str, dict[str, float]] = field(default_factory=dict)
    hold_s: float = 0.0
    separation_min_m: float | None = None
    overtake_within_m: float | None = None
    task_rewards: dict[str, float] = field(default_factory=dict)
    success_rewards: dict[str, float] = field(default_factory=dict)
    source: str = field(default="", compare=False)

    @property
    def hold_steps(self) -> int:
        """Consecutive agent steps the condition must hold: 1 + hold_s / agent step (1 = at once)."""
        return 1 + round(self.hold_s / self.agent_step_s)

    def judge(self, zone_m: float | None = None) -> "MissionJudge":
        """A fresh judge for one flight of this mission (``zone_m``: the curriculum's T)."""
        return MissionJudge(self, zone_m)

    def failure(self, geometry: Geometry, own_alt_m: float) -> str | None:
        """The failure the state is in now (crash, near miss, overtake), else None."""
        if own_alt_m < self.crash_altitude_m:  # Eq. (6) / (12)
            return CRASH
        if self.separation_min_m is not None and geometry.distance_m < self.separation_min_m:
            return NEAR_MISS
        if geometry.aspect_angle_rad > self.overtake_aspect_angle_rad and (  # Eq. (7) / (13)
                self.overtake_within_m is None or geometry.distance_m < self.overtake_within_m):
            return OVERTAKE
        return None

    def step_weights(self, variant: str = "paper") -> dict[str, float]:
        """The step-reward parameters of a reward variant: the paper's, with the file's overrides."""
        return {**self.step_rewards, **self.variant_step_rewards.get(variant, {})}

    def termination(self, geometry: Geometry, own_alt_m: float, own_theta_rad: float,
                    own_psi_rad: float, steps: int, zone_m: float | None = None) -> str | None:
        """Why a one-step (``hold_s`` = 0) mission ends after ``steps`` agent steps, or None.

        Stateless, for the paper's missions; a mission with ``hold_s`` needs a
        :class:`MissionJudge`. ``zone_m`` is the curriculum's target zone T (default: the
        final goal G). Failures are checked first: a success condition met while
        crashing is still a crash.
        """
        if self.hold_s:
            raise ValueError(f"mission {self.name!r} holds its condition for {self.hold_s} s: "
                             "judge it with Mission.judge(), not termination()")
        return self.judge(zone_m).update(geometry, own_alt_m, own_theta_rad, own_psi_rad, steps)

    def is_success(self, geometry: Geometry, own_theta_rad: float, own_psi_rad: float,
                   zone_m: float | None = None) -> bool:
        """The success condition at this instant (held for ``hold_s`` it ends the mission)."""
        s = self.success
        distance_m = s["distance_m"] if zone_m is None else zone_m
        heading_error = abs(wrap_pi(geometry.heading_to_target_rad - own_psi_rad))
        if not (geometry.distance_m < distance_m and heading_error < s["heading_error_max_rad"]):
            return False
        if "hca_max_rad" in s and geometry.heading_cross_angle_rad >= s["hca_max_rad"]:
            return False
        if self.kind == "approach":  # Eq. (5)
            return abs(geometry.dz_m) < s["altitude_diff_max_m"] and abs(own_theta_rad) < s["pitch_max_rad"]
        if "altitude_difference_max_m" in s and abs(geometry.dz_m) >= s["altitude_difference_max_m"]:
            return False
        return geometry.aspect_angle_rad < s["aspect_angle_max_rad"]  # Eq. (11)


class MissionJudge:
    """Judges one flight of one mission step by step: failures, the hold timer, timeout.

    ``update`` is called once per agent step with the state after it and returns why the
    mission ends now, or None. ``held_steps`` counts the consecutive steps the success
    condition has held (reset to 0 by any step where it does not).
    """

    def __init__(self, mission: Mission, zone_m: float | None = None):
        self.mission, self.zone_m = mission, zone_m
        self.held_steps = 0
        self.condition = False  # the condition at the last update

    def update(self, geometry: Geometry, own_alt_m: float, own_theta_rad: float,
               own_psi_rad: float, steps: int) -> str | None:
        m = self.mission
        reason = m.failure(geometry, own_alt_m)
        self.condition = m.is_success(geometry, own_theta_rad, own_psi_rad, self.zone_m)
        self.held_steps = self.held_steps + 1 if self.condition else 0
        if reason is not None:
            return reason
        if self.held_steps >= m.hold_steps:
            return SUCCESS
        if steps >= m.timeout_steps:  # Eq. (8) / (14)
            return TIMEOUT
        return None


def available_missions() -> list[str]:
    return toml_names(MISSION_DIR)


def load_mission(name_or_path: str | Path) -> Mission:
    """A shipped mission by name (``approach``, ``track``) or a mission file by path."""
    path = named_toml(name_or_path, MISSION_DIR, "mission", MissionError)
    return _parse(read_toml(path, "mission", MissionError), str(path))


def _si(table: dict, where: str, source: str) -> dict[str, float]:
    out = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MissionError(f"{source}: field {where}{key} = {value!r}: expected a number")
        if key.endswith("_deg"):
            out[key[:-4] + "_rad"] = math.radians(value)
        elif key.endswith("_km") and not key.endswith("_per_km"):
            out[key[:-3] + "_m"] = float(value) * 1000.0
        else:
            out[key] = float(value)
    return out


def _require(table: dict, keys, where: str, source: str, optional=()) -> None:
    missing = [k for k in keys if k not in table]
    if missing:
        raise MissionError(f"{source}: missing field(s) {', '.join(where + k for k in missing)} "
                           "(after unit conversion: *_deg -> *_rad, *_km -> *_m)")
    unknown = sorted(set(table) - set(keys) - set(optional))
    if unknown:
        raise MissionError(f"{source}: unknown field(s) {', '.join(where + k for k in unknown)}; "
                           f"expected {sorted(keys)}" + (f", optionally {sorted(optional)}" if optional else ""))


def _parse(data: dict, source: str) -> Mission:
    def table(key: str) -> dict:
        value = data.get(key)
        if not isinstance(value, dict):
            raise MissionError(f"{source}: missing table [{key}]")
        return value

    def scalar(key: str, kind: type):
        if key not in data:
            raise MissionError(f"{source}: missing field {key}")
        value = data[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise MissionError(f"{source}: field {key} = {value!r}: expected {kind.__name__}")
        return value

    kind = scalar("kind", str)
    if kind not in KINDS:
        raise MissionError(f"{source}: field kind = {kind!r}: expected one of {KINDS}")
    known_top = {"name", "kind", "description", "scenario", "agent_step_s", "timeout_steps",
                 "success", "failure", "episode_rewards", "step_rewards", "curriculum", "variants",
                 "task_rewards", "success_rewards"}
    unknown = sorted(set(data) - known_top)
    if unknown:
        raise MissionError(f"{source}: unknown field(s) {unknown}; expected among {sorted(known_top)}")
    success = _si(table("success"), "success.", source)
    _require(success, _SUCCESS_KEYS[kind], "success.", source, optional=_OPTIONAL_SUCCESS_KEYS)
    hold_s = success.pop("hold_s", 0.0)
    if hold_s < 0:
        raise MissionError(f"{source}: field success.hold_s = {hold_s!r}: expected >= 0 s")
    failure = _si(table("failure"), "failure.", source)
    _require(failure, ("crash_altitude_m", "overtake_aspect_angle_rad"), "failure.", source,
             optional=_OPTIONAL_FAILURE_KEYS)
    episode = _si(table("episode_rewards"), "episode_rewards.", source)
    _require(episode, (SUCCESS, CRASH, OVERTAKE, TIMEOUT), "episode_rewards.", source, optional=(NEAR_MISS,))
    episode.setdefault(NEAR_MISS, episode[CRASH])  # a near miss costs what a crash costs
    task = _si(data.get("task_rewards", {}), "task_rewards.", source)
    _require(task, (), "task_rewards.", source, optional=_TASK_REWARD_KEYS[kind])
    success_rewards = _si(data.get("success_rewards", {}), "success_rewards.", source)
    _require(success_rewards, (), "success_rewards.", source, optional=_SUCCESS_REWARD_KEYS[kind])
    negative = sorted(k for k, v in success_rewards.items() if v < 0)
    if negative:
        raise MissionError(f"{source}: success_rewards {', '.join(negative)} < 0: expected weights, a penalty's "
                           "size and distances >= 0")
    if not 0.0 < success_rewards.get("inner_share", 1.0) <= 1.0:
        raise MissionError(f"{source}: success_rewards.inner_share = {success_rewards['inner_share']!r}: expected a "
                           "share of each success bound in (0, 1]")
    step = _si(table("step_rewards"), "step_rewards.", source)
    _require(step, _STEP_REWARD_KEYS[kind], "step_rewards.", source)
    variants = {}
    for name, spec in data.get("variants", {}).items():
        if not isinstance(spec, dict) or set(spec) - {"step_rewards"}:
            raise MissionError(f"{source}: [variants.{name}] may hold only a step_rewards table")
        overrides = _si(spec.get("step_rewards", {}), f"variants.{name}.step_rewards.", source)
        unknown = sorted(set(overrides) - set(_STEP_REWARD_KEYS[kind]))
        if unknown:
            raise MissionError(f"{source}: unknown field(s) {unknown} in [variants.{name}.step_rewards]")
        variants[name] = overrides
    cur = _si(table("curriculum"), "curriculum.", source)
    _require(cur, ("success_score", "zone_start_m", "zone_step_m"), "curriculum.", source)
    timeout = scalar("timeout_steps", int)
    agent_step = scalar("agent_step_s", float)
    if timeout <= 0 or agent_step <= 0:
        raise MissionError(f"{source}: timeout_steps and agent_step_s must be positive")
    return Mission(
        name=scalar("name", str), kind=kind, description=data.get("description", ""),
        scenario=scalar("scenario", str), agent_step_s=agent_step, timeout_steps=timeout,
        success=success, crash_altitude_m=failure["crash_altitude_m"],
        overtake_aspect_angle_rad=failure["overtake_aspect_angle_rad"],
        episode_rewards=episode, step_rewards=step,
        curriculum=Curriculum(success_score=cur["success_score"], zone_start_m=cur["zone_start_m"],
                              zone_step_m=cur["zone_step_m"], goal_m=success["distance_m"]),
        variant_step_rewards=variants, hold_s=hold_s,
        separation_min_m=failure.get("separation_min_m"), overtake_within_m=failure.get("overtake_within_m"),
        task_rewards=task, success_rewards=success_rewards, source=source,
    )
