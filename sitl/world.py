"""The simulated world: the JSBSim own-ship, the kinematic target and one sim clock.

``World.reset(seed, noise_scale)`` starts a flight from a scenario (seeded: the same
seed and scale give the same trajectory bit for bit); ``World.step(controls)`` holds
the controls for one control period (0.2 s = 24 JSBSim frames at 120 Hz by default)
and advances the target by the same time.
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from .fdm import Controls, FlightDynamics, InitialConditions, TrimResult
from .scenario import Scenario, load_scenario
from .state import AircraftState
from .target import Target, offset_lat_lon_deg

DEFAULT_CONTROL_PERIOD_S = 0.2


class WorldState(NamedTuple):
    """Own-ship and target at the same instant of the world clock."""

    time_s: float
    own: AircraftState
    target: AircraftState


class World:
    """Own-ship + target + clock. Build once per process; ``reset`` per flight."""

    def __init__(self, aircraft: str = "uav_type1", scenario: str | Scenario = "approach",
                 control_period_s: float = DEFAULT_CONTROL_PERIOD_S, seed: int | None = None):
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.fdm = FlightDynamics(aircraft)
        frames = control_period_s * self.fdm.frame_rate_hz
        if frames < 1 or abs(frames - round(frames)) > 1e-9:
            raise ValueError(
                f"control_period_s={control_period_s!r}: expected a whole number of "
                f"1/{self.fdm.frame_rate_hz} s frames"
            )
        self.frames_per_step = round(frames)
        self.control_period_s = self.frames_per_step / self.fdm.frame_rate_hz
        self.target = Target(self.scenario.target.manoeuvre)
        self.rng = np.random.default_rng(seed)
        self.steps = 0
        self.start: InitialConditions | None = None
        self.state: WorldState | None = None

    @property
    def time_s(self) -> float:
        # Counted in whole frames, so that the clock never drifts from JSBSim's.
        return self.steps * self.frames_per_step / self.fdm.frame_rate_hz

    @property
    def trim(self) -> TrimResult | None:
        return self.fdm.trim

    def reset(self, seed: int | None = None, noise_scale: float = 0.0,
              alt_offset_m: float = 0.0) -> WorldState:
        """Start a flight: own-ship at the scenario's start plus noise, trimmed; target placed.

        ``alt_offset_m`` shifts the own-ship's start altitude (the paper's Experiment 4).
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        scenario = self.scenario
        start = scenario.sample_start(self.rng, noise_scale)
        if alt_offset_m:
            start = dataclasses.replace(start, alt_m=start.alt_m + alt_offset_m)
        self.start = start
        own = self.fdm.reset(start)
        nominal = scenario.own_ship
        t = scenario.target
        lat, lon = offset_lat_lon_deg(
            nominal.lat_deg, nominal.lon_deg, nominal.alt_m,
            t.range_m * math.cos(t.bearing_rad), t.range_m * math.sin(t.bearing_rad),
        )
        self.target.manoeuvre = t.manoeuvre
        target = self.target.reset(lat, lon, nominal.alt_m + t.alt_offset_m, t.heading_rad, t.speed_mps)
        self.steps = 0
        self.state = WorldState(0.0, own, target)
        return self.state

    def step(self, controls: Controls) -> WorldState:
        """Hold ``controls`` for one control period; own-ship and target advance together."""
        own = self.fdm.step(controls, self.frames_per_step)
        target = self.target.step(self.control_period_s)
        self.steps += 1
        self.state = WorldState(self.time_s, own, target)
        return self.state

    def handover(self) -> None:
        """The mission phase changed (Module #1 -> #2): the target starts its next manoeuvre."""
        after = self.scenario.target.after_handover
        if after is not None:
            self.target.restart_manoeuvre(after)

