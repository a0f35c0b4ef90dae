"""Gymnasium environments over ``sitl.world``: one mission, or missions in sequence.

``MissionEnv("uav_type1", ["track"])`` is Mission 2 for Module #2;
``MissionEnv("uav_type1", ["approach", "track"])`` is the combined mission of Experiment 3:
the same rewards switched at Mission 1's success condition, the target starting its
Mission 2 manoeuvre at the handover, and no phase input in the observation.

Spaces
    observation  Box(-10, 10, (100,), float32): ``companion.observation`` (20 values x 5 steps)
    action       Box([-1, -1, 0, -1], [1, 1, 1, 1], float32): (s_x, s_y, tau, rho),
                 mapped by ``companion.action`` (the one tested mapping)
Rewards
    ``training.rewards``: per-step scores plus the episode reward at the end
    (``reward="paper"`` or ``"finish"``).
Start
    The mission's scenario (``sitl/scenarios``), start noise scaled by the curriculum's N,
    an optional altitude offset (Experiment 4), seeded through ``reset(seed=...)``.
Scenario
    The mission's scenario (a distribution: ranges and choices drawn per episode from
    the episode's seed), or ``scenario=`` (name, path or ``sitl.Scenario``) to fly the
    mission over another one; a chain's scenario is ``COMBINED_SCENARIOS``' entry.
Flight mode
    ``flight_mode="manual"`` (the default: the action moves the surfaces) or ``"stabilised"``
    (s_x, s_y are roll / pitch targets, flown by ``sitl.stabilised``'s inner loops at every
    JSBSim frame, as the SITL vehicle flies them); every episode starts in it, and
    ``set_flight_mode`` changes it for the rest of the flight (a module chain's handover).
Sensing
    ``sensor=``: the observation is built from what the link gives the pilot (``sitl.link_model``,
    the code the SITL's companion stream runs): a ``LinkModel`` (delays of own-ship and target
    apart, the target's report rate, dropouts, noise) or a ``LinkFamily`` drawn per episode (the
    ``[link]`` table), or the first form, ``SensorModel`` / ``SensorFamily`` (``training.sensing``).
    The link's generator is the episode's (``sensor_used``: the model flown; a family's draws are
    in ``info["drawn"]`` as ``link.<field>``). Rewards and mission ends use the true state.
    ``privileged=True`` keeps the same observation built from the true state as well, in
    ``env.truth`` (after each reset and step): what a privileged teacher labels from.
After success
    ``after_success_s > 0`` (evaluation only): the flight goes on that long after the last
    mission's success, with the same module, to measure how well the condition holds
    (``info["hold_share"]``, ``closest_after_success_m``); the episode still ends as a
    success even if it fails in that window (``info["after_reason"]`` says so).
Reference point of x, y
    ``reference="flight"``: the flight's start throughout (one network flies every mission:
    Experiment 3-2, and training); ``"mission"``: each mission's start, moved to the UAV's
    position at the handover -- what a chain of modules sees (``companion.modules``), used
    by ``training.evaluate`` for chains.
Episode end
    success, crash, overtake -> ``terminated``; timeout -> ``truncated`` (per phase, at
    the mission's ``timeout_steps``); a non-finite flight-model state counts as a crash.
    ``info`` at the end: ``reason``, ``success`` (the condition), ``score``,
    ``score_success`` (score >= R_s), ``phase``, ``steps``, ``D_km``, ``AA_deg``,
    ``HCA_deg``, ``dz_m``, ``zone_km``, ``noise_scale``, ``time_to_success_s``,
    ``stick_rate_per_s`` (mean |d s_x| + |d s_y| per second), ``fuel_used_kg`` (to the
    mission's end), ``drawn`` (what the scenario drew), and with ``after_success_s``:
    ``hold_share``, ``closest_after_success_m``, ``after_reason``.

Version history: v4 (this): the link model (LinkModel / LinkFamily); v3: the flight mode; v2: mission judges (hold timers, near miss), scenario distributions,
sensing, the after-success window; v1: the paper's missions. Observation layout 1, action mapping 1.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from modpilot.companion.action import ACTION_HIGH, ACTION_LOW, action_to_stick
from modpilot.companion.geometry import relative_geometry
from modpilot.companion.missions import CRASH, SUCCESS, TIMEOUT, Mission, load_mission
from modpilot.companion.observation import CLIP, OBSERVATION_SIZE, ObservationStack, state_vector
from modpilot.companion.sequence import MissionSequence
from modpilot.mavlink_defs.flight_modes import DEFAULT_FLIGHT_MODE
from modpilot.mavlink_defs.manual_control import StickCommand
from modpilot.sitl import Controls, NonFiniteStateError, Scenario, World, load_scenario
from modpilot.sitl.state import FT_TO_M

from .curriculum import Algorithm2
from .rewards import episode_reward, score_step
from .sensing import Given, SensorModel, flight_link

# A chain of missions flies one scenario: keyed by mission names, then by kinds.
COMBINED_SCENARIOS = {("approach-hold", "track-hold"): "approach+track-any",
                      ("approach", "track"): "approach+track"}
LB_TO_KG = 0.45359237
FUEL_PROPERTY = "propulsion/total-fuel-lbs"


def combined_scenario(missions: Sequence[Mission]) -> str | None:
    """The scenario a sequence of missions flies (one mission: its own)."""
    if len(missions) == 1:
        return missions[0].scenario
    names, kinds = tuple(m.name for m in missions), tuple(m.kind for m in missions)
    return COMBINED_SCENARIOS.get(names) or COMBINED_SCENARIOS.get(kinds)


class MissionEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, aircraft: str = "uav_type1", missions: Sequence[str | Mission] = ("track",),
                 reward: str = "finish", gamma: float = 0.99, curriculum: Algorithm2 | None = None,
                 noise_scale: float = 0.0, alt_offset_ft: float = 0.0, record: bool = False,
                 reference: str = "flight", scenario: str | Scenario | None = None,
                 sensor: Given | None = None, after_success_s: float = 0.0,
                 flight_mode: str = DEFAULT_FLIGHT_MODE, privileged: bool = False):
        super().__init__()
        if isinstance(missions, (str, Mission)):
            missions = [missions]
        self.missions = [m if isinstance(m, Mission) else load_mission(m) for m in missions]
        steps = {m.agent_step_s for m in self.missions}
        if len(steps) != 1:
            raise ValueError(f"missions in sequence must share one agent step, got {sorted(steps)}")
        if scenario is None:
            scenario = combined_scenario(self.missions)
            if scenario is None:
                raise ValueError(f"no scenario combines missions {[m.name for m in self.missions]}; known: "
                                 f"{list(COMBINED_SCENARIOS)} (or pass scenario=)")
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario)
        self.world = World(aircraft, scenario, control_period_s=steps.pop(), flight_mode=flight_mode)
        self.flight_mode = flight_mode  # every episode starts in it
        self.aircraft = aircraft
        self.reward_variant = reward
        self.gamma = gamma
        self.curriculum = curriculum
        self.noise_scale = noise_scale
        self.alt_offset_m = alt_offset_ft * FT_TO_M
        if reference not in ("flight", "mission"):
            raise ValueError(f"reference={reference!r}: expected 'flight' (x, y from the flight's start: one "
                             "network for all missions) or 'mission' (from each mission's start: a module chain)")
        self.reference = reference
        if sensor is not None and not isinstance(sensor, Given):
            raise TypeError(f"sensor={sensor!r}: expected a SensorModel, SensorFamily, LinkModel, LinkFamily or LinkMix")
        self.sensor_model = sensor or SensorModel()
        if after_success_s < 0:
            raise ValueError(f"after_success_s={after_success_s!r}: expected >= 0")
        self.after_success_steps = round(after_success_s / self.world.control_period_s)
        self.record = record
        self.observation_space = gym.spaces.Box(-CLIP, CLIP, (OBSERVATION_SIZE,), np.float32)
        self.action_space = gym.spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)
        self._stack = ObservationStack()
        # privileged: the same observation built from the true state (``truth``), for a teacher that
        # labels what a pilot seeing only the link should do (training.dagger --privileged-teacher)
        self._truth_stack = ObservationStack() if privileged else None
        self.truth: np.ndarray | None = None
        self.trajectory: list[dict[str, float]] = []
        self.success_score = sum(m.curriculum.success_score for m in self.missions)
        self._weights = [m.step_weights(reward) for m in self.missions]

    # ------------------------------------------------------------------ curriculum
    def attach_curriculum(self, algorithm: Algorithm2 | None) -> None:
        self.curriculum = algorithm

    @property
    def mission(self) -> Mission:
        return self._sequence.mission

    @property
    def phase(self) -> int:
        return self._sequence.phase

    @property
    def phase_steps(self) -> int:
        return self._sequence.phase_steps

    @property
    def flight_reference(self) -> tuple[float, float]:
        """(lat, lon) where the flight began, as the pilot saw it: a companion's x = y = 0."""
        return self._flight_reference

    @property
    def last_phase(self) -> bool:
        return self._sequence.last_phase

    def set_flight_mode(self, mode: str) -> None:
        """Fly the rest of this flight in ``mode`` ("manual" or "stabilised"; ``sitl.World.set_flight_mode``):
        a chain's next module flies in its own mode. The next episode starts in ``flight_mode`` again."""
        self.world.set_flight_mode(mode)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        if self.curriculum is not None:
            zone_m, noise = self.curriculum.next_episode()
        else:
            zone_m, noise = None, self.noise_scale
        self.zone_m = options.get("zone_m", zone_m)
        noise = options.get("noise_scale", noise)
        # The world draws its scenario and start noise from the env's seeded generator.
        world_seed = int(self.np_random.integers(2**63 - 1))
        self.world.set_flight_mode(self.flight_mode)
        state = self.world.reset(seed=world_seed, noise_scale=noise,
                                 alt_offset_m=options.get("alt_offset_m", self.alt_offset_m))
        self.noise_used = noise
        self.steps = 0
        self.score = 0.0
        # a family (training, suites): this episode's link drawn from its seed; a model: as given
        self.sensor_used, self._link, self.link_drawn = flight_link(self.sensor_model, world_seed,
                                                                     self.world.control_period_s)
        own, target = self._link.reset(state.time_s, state.own, state.target)
        self.seen = (own, target)  # what the pilot sees (the sensor's telemetry), for a pilot that builds its own
        # the missions, the handover, the end: companion.sequence, as the companion flies them;
        # x = y = 0 where the flight starts (the vehicle's home)
        self._sequence = MissionSequence(self.missions, move_reference=self.reference == "mission",
                                         final_zone_m=self.zone_m)
        self._sequence.begin(own.lat_deg, own.lon_deg)
        self._flight_reference = (own.lat_deg, own.lon_deg)
        self._geometry = relative_geometry(state.own, state.target)
        self._attitude = (state.own.theta_rad, state.own.psi_rad)  # at _geometry (the success reward's potential)
        self._held = 0  # steps the active mission's success condition has held (the success reward's hold)
        self._fuel_start_lbs = self.world.fdm[FUEL_PROPERTY]
        self._stats = {"stick_change": 0.0, "fuel_used_kg": math.nan, "time_to_success_s": math.nan}
        self._previous_stick = None
        self._after: dict | None = None  # the after-success window, once it is open
        self.trajectory = []
        self._record(state, None)
        obs = self._stack.reset(state_vector(own, relative_geometry(own, target), *self._sequence.reference))
        if self._truth_stack is not None:
            self.truth = self._truth_stack.reset(state_vector(state.own, self._geometry, *self._sequence.reference))
        return obs, {"phase": 0}

    def step(self, action):
        """One agent step: ``action`` is the network's action vector or a ready StickCommand (ModularPilot)."""
        stick = action if isinstance(action, StickCommand) else action_to_stick(action)
        previous = self._geometry
        try:
            state = self.world.step(Controls(*stick))  # StickCommand's fields are Controls' own, in order
        except NonFiniteStateError:
            return self._finish(CRASH, previous, self._stack.vector(), nonfinite=True)
        self.steps += 1
        if self._previous_stick is not None:
            self._stats["stick_change"] += (abs(stick.aileron_norm - self._previous_stick.aileron_norm)
                                            + abs(stick.elevator_norm - self._previous_stick.elevator_norm))
        self._previous_stick = stick
        g = relative_geometry(state.own, state.target)
        self._geometry = g
        own, target = self._link.observe(state.time_s, state.own, state.target)
        self.seen = (own, target)
        seen = g if own is state.own and target is state.target else relative_geometry(own, target)  # perfect: reuse
        obs = self._stack.push(state_vector(own, seen, *self._sequence.reference))
        if self._truth_stack is not None:
            self.truth = self._truth_stack.push(state_vector(state.own, g, *self._sequence.reference))
        self._record(state, stick)
        if self._after is not None:
            return self._after_step(g, state, obs)
        mission = self.mission
        held = self._held
        if self.reward_variant == "success":  # as the judge counts it (at the final goal: no curriculum zone)
            self._held = held + 1 if mission.is_success(g, state.own.theta_rad, state.own.psi_rad) else 0
        reward = score_step(mission, self.reward_variant, g, previous, state.own.theta_rad, state.own.psi_rad,
                            self._weights[self.phase], previous_attitude=self._attitude, held=(held, self._held),
                            gamma=self.gamma)
        self._attitude = (state.own.theta_rad, state.own.psi_rad)
        self.score += reward
        # judged on the true state (a pilot fooled by its sensors fails for real); the reference
        # moves to where the pilot sees itself, as the companion's does
        verdict = self._sequence.judge(g, state.own.alt_m, state.own.theta_rad, state.own.psi_rad,
                                       own.lat_deg, own.lon_deg)
        reason = verdict.reason
        if verdict.handover:  # the next mission has begun
            self.world.handover()
            self._held = 0
            if verdict.moved_m is not None:  # the next module's x, y begin here (companion.observation)
                obs = self._stack.move_reference(*verdict.moved_m)
                if self._truth_stack is not None:
                    self.truth = self._truth_stack.move_reference(*verdict.moved_m)
            return obs, reward, False, False, {"phase": self.phase, "handover": True}
        if reason is None:
            return obs, reward, False, False, {"phase": self.phase}
        self._stats["fuel_used_kg"] = (self._fuel_start_lbs - self.world.fdm[FUEL_PROPERTY]) * LB_TO_KG
        if reason == SUCCESS:
            self._stats["time_to_success_s"] = self.world.time_s
            if self.after_success_steps:  # evaluation: keep flying, measure how the condition holds
                end = episode_reward(mission, reason, self.reward_variant, self.gamma)
                self.score += end
                self._after = {"steps": 0, "held": 0, "closest_m": g.distance_m, "reason": None}
                return obs, reward + end, False, False, {"phase": self.phase, "success": True}
        return self._finish(reason, g, obs, reward=reward)

    def _after_step(self, g, state, obs):
        """One step of the after-success window: the condition's share, the closest pass, failures."""
        a = self._after
        a["steps"] += 1
        a["closest_m"] = min(a["closest_m"], g.distance_m)
        failure = self.mission.failure(g, state.own.alt_m)
        a["held"] += self.mission.is_success(g, state.own.theta_rad, state.own.psi_rad)
        if failure is not None or a["steps"] >= self.after_success_steps:
            a["reason"] = failure
            return self._finish(SUCCESS, g, obs, scored=True)
        return obs, 0.0, False, False, {"phase": self.phase}

    def _finish(self, reason, g, obs, reward: float = 0.0, nonfinite: bool = False, scored: bool = False):
        if not scored:
            steps_left = self.mission.timeout_steps - self.phase_steps
            end = episode_reward(self.mission, reason, self.reward_variant, self.gamma, steps_left=steps_left,
                                 held_steps=self._held)
            reward += end
            self.score += end
        if math.isnan(self._stats["fuel_used_kg"]):
            self._stats["fuel_used_kg"] = (self._fuel_start_lbs - self.world.fdm[FUEL_PROPERTY]) * LB_TO_KG
        if self.curriculum is not None:
            self.curriculum.episode_end(self.score, reason == SUCCESS)
        dt = self.world.control_period_s
        info = {
            "phase": self.phase, "reason": reason, "success": reason == SUCCESS,
            "score": self.score, "score_success": self.score >= self.success_score,
            "steps": self.steps, "D_km": g.distance_m / 1000.0,
            "AA_deg": math.degrees(g.aspect_angle_rad), "HCA_deg": math.degrees(g.heading_cross_angle_rad),
            "dz_m": g.dz_m,
            "zone_km": (self.zone_m if self.zone_m is not None else self.mission.curriculum.goal_m) / 1000.0,
            "noise_scale": self.noise_used, "nonfinite": nonfinite,
            "time_to_success_s": self._stats["time_to_success_s"],
            "stick_rate_per_s": self._stats["stick_change"] / max(1, self.steps - 1) / dt,
            "fuel_used_kg": self._stats["fuel_used_kg"],
            "drawn": {**(getattr(self.world, "drawn", {}) or {}), **self.link_drawn},
        }
        if self._after is not None:
            a = self._after
            info.update(hold_share=a["held"] / max(1, a["steps"]), closest_after_success_m=a["closest_m"],
                        after_reason=a["reason"], after_steps=a["steps"])
        return obs, reward, reason != TIMEOUT, reason == TIMEOUT, info

    def _record(self, state, stick) -> None:
        if not self.record:
            return
        own, tgt = state.own, state.target
        self.trajectory.append({
            "t_s": state.time_s, "phase": self.phase,
            "own_lat_deg": own.lat_deg, "own_lon_deg": own.lon_deg, "own_alt_m": own.alt_m,
            "own_roll_deg": math.degrees(own.phi_rad), "own_pitch_deg": math.degrees(own.theta_rad),
            "own_heading_deg": math.degrees(own.psi_rad),
            "tgt_lat_deg": tgt.lat_deg, "tgt_lon_deg": tgt.lon_deg, "tgt_alt_m": tgt.alt_m,
            "tgt_roll_deg": math.degrees(tgt.phi_rad), "tgt_pitch_deg": math.degrees(tgt.theta_rad),
            "tgt_heading_deg": math.degrees(tgt.psi_rad),
            "D_m": self._geometry.distance_m, "AA_deg": math.degrees(self._geometry.aspect_angle_rad),
            "HCA_deg": math.degrees(self._geometry.heading_cross_angle_rad),
            "tas_mps": own.tas_mps,
            "aileron": stick[0] if stick else 0.0, "elevator": stick[1] if stick else 0.0,
            "rudder": stick[2] if stick else 0.0, "throttle": stick[3] if stick else 0.0,
        })
