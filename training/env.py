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
    ``HCA_deg``, ``zone_km``, ``noise_scale``.

Version history: v1 (this), observation layout 1, action mapping 1.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from companion.action import ACTION_HIGH, ACTION_LOW, action_to_stick
from companion.geometry import ned_offset_m, relative_geometry
from companion.missions import CRASH, SUCCESS, TIMEOUT, Mission, load_mission
from companion.observation import CLIP, OBSERVATION_SIZE, ObservationStack, state_vector
from sitl import Controls, NonFiniteStateError, World, load_scenario
from sitl.state import FT_TO_M

from .curriculum import Algorithm2
from .rewards import episode_reward, step_reward

COMBINED_SCENARIOS = {("approach", "track"): "approach+track"}


class MissionEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, aircraft: str = "uav_type1", missions: Sequence[str | Mission] = ("track",),
                 reward: str = "finish", gamma: float = 0.99, curriculum: Algorithm2 | None = None,
                 noise_scale: float = 0.0, alt_offset_ft: float = 0.0, record: bool = False,
                 reference: str = "flight"):
        super().__init__()
        if isinstance(missions, (str, Mission)):
            missions = [missions]
        self.missions = [m if isinstance(m, Mission) else load_mission(m) for m in missions]
        steps = {m.agent_step_s for m in self.missions}
        if len(steps) != 1:
            raise ValueError(f"missions in sequence must share one agent step, got {sorted(steps)}")
        names = tuple(m.name for m in self.missions)
        kinds = tuple(m.kind for m in self.missions)  # a mission variant (track-handover) combines as its kind
        scenario = self.missions[0].scenario if len(names) == 1 else COMBINED_SCENARIOS.get(kinds)
        if scenario is None:
            raise ValueError(f"no scenario combines missions {names} (kinds {kinds}); known: "
                             f"{list(COMBINED_SCENARIOS)}")
        self.world = World(aircraft, load_scenario(scenario), control_period_s=steps.pop())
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
        self.record = record
        self.observation_space = gym.spaces.Box(-CLIP, CLIP, (OBSERVATION_SIZE,), np.float32)
        self.action_space = gym.spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)
        self._stack = ObservationStack()
        self.trajectory: list[dict[str, float]] = []
        self.success_score = sum(m.curriculum.success_score for m in self.missions)
        self._weights = [m.step_weights(reward) for m in self.missions]

    # ------------------------------------------------------------------ curriculum
    def attach_curriculum(self, algorithm: Algorithm2 | None) -> None:
        self.curriculum = algorithm

    @property
    def mission(self) -> Mission:
        return self.missions[self.phase]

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
        # The world draws its start noise from the env's seeded generator.
        world_seed = int(self.np_random.integers(2**63 - 1))
        state = self.world.reset(seed=world_seed, noise_scale=noise,
                                 alt_offset_m=options.get("alt_offset_m", self.alt_offset_m))
        self.noise_used = noise
        self.phase = 0
        self.phase_steps = 0
        self.steps = 0
        self.score = 0.0
        ref = self.world.scenario.own_ship
        self._ref = (ref.lat_deg, ref.lon_deg)
        self._geometry = relative_geometry(state.own, state.target)
        self.trajectory = []
        self._record(state, None)
        obs = self._stack.reset(state_vector(state.own, self._geometry, *self._ref))
        return obs, {"phase": 0}

    def step(self, action):
        stick = action_to_stick(action)
        previous = self._geometry
        try:
            state = self.world.step(Controls(*stick))
        except NonFiniteStateError:
            return self._finish(CRASH, previous, self._stack.vector(), stick, nonfinite=True)
        self.steps += 1
        self.phase_steps += 1
        g = relative_geometry(state.own, state.target)
        self._geometry = g
        mission = self.mission
        reward = step_reward(mission, g, previous.distance_m, state.own.theta_rad, state.own.psi_rad,
                             self._weights[self.phase])
        self.score += reward
        self._record(state, stick)
        obs = self._stack.push(state_vector(state.own, g, *self._ref))
        last_phase = self.phase == len(self.missions) - 1
        reason = mission.termination(g, state.own.alt_m, state.own.theta_rad, state.own.psi_rad,
                                     self.phase_steps, self.zone_m if last_phase else None)
        if reason == SUCCESS and not last_phase:  # hand over to the next mission
            self.phase += 1
            self.phase_steps = 0
            self.world.handover()
            if self.reference == "mission":  # the next module's x, y begin here (companion.observation)
                north, east, _ = ned_offset_m(*self._ref, state.own.alt_m, state.own.lat_deg, state.own.lon_deg,
                                              state.own.alt_m)
                obs = self._stack.move_reference(north, east)
                self._ref = (state.own.lat_deg, state.own.lon_deg)
            return obs, reward, False, False, {"phase": self.phase, "handover": True}
        if reason is None:
            return obs, reward, False, False, {"phase": self.phase}
        return self._finish(reason, g, obs, stick, reward=reward)

    def _finish(self, reason, g, obs, stick, reward: float = 0.0, nonfinite: bool = False):
        end = episode_reward(self.mission, reason, self.reward_variant, self.gamma)
        reward += end
        self.score += end
        if self.curriculum is not None:
            self.curriculum.episode_end(self.score, reason == SUCCESS)
        info = {
            "phase": self.phase, "reason": reason, "success": reason == SUCCESS,
            "score": self.score, "score_success": self.score >= self.success_score,
            "steps": self.steps, "D_km": g.distance_m / 1000.0,
            "AA_deg": math.degrees(g.aspect_angle_rad), "HCA_deg": math.degrees(g.heading_cross_angle_rad),
            "zone_km": (self.zone_m if self.zone_m is not None else self.mission.curriculum.goal_m) / 1000.0,
            "noise_scale": self.noise_used, "nonfinite": nonfinite,
        }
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
