"""The simulated world: the JSBSim own-ship, the kinematic target and one sim clock.

``World.reset(seed, noise_scale)`` starts a flight from a scenario: it draws the
scenario's ranges and choices, then Table 4's start noise, from the world's generator
(seeded: the same seed and scale give the same draw and trajectory bit for bit); what
was drawn is ``World.drawn``. ``World.step(controls)`` holds the controls for one
control period (0.2 s = 24 JSBSim frames at 120 Hz by default) and advances the target
by the same time.

Flight modes (``mavlink_defs.flight_modes.FLIGHT_MODE_NAMES``, the names a module contract's
``flight_mode`` uses): in "manual" (the default) the controls are the surfaces, as they always
were; in "stabilised" they are roll / pitch targets, throttle and pedal, and the inner loops of
``sitl.stabilised`` fly the surfaces at every JSBSim frame of the period. ``flight_mode=`` sets
it per world, ``set_flight_mode`` mid-flight; the loops start afresh at every reset and at every
change of mode. They run inside JSBSim (``sitl.stabilised.JsbsimLoops``): a step is one write of
the pilot's targets and 24 JSBSim frames.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from modpilot.mavlink_defs.flight_modes import DEFAULT_FLIGHT_MODE, MANUAL, STABILISED, check_flight_mode

from .fdm import Controls, FlightDynamics, InitialConditions, TrimResult
from .scenario import Scenario, ScenarioDraw, load_scenario
from .stabilised import JsbsimLoops, load_gains
from .state import AircraftState
from .target import Target

DEFAULT_CONTROL_PERIOD_S = 0.2


class WorldState(NamedTuple):
    """Own-ship and target at the same instant of the world clock."""

    time_s: float
    own: AircraftState
    target: AircraftState


class World:
    """Own-ship + target + clock. Build once per process; ``reset`` per flight."""

    def __init__(self, aircraft: str = "uav_type1", scenario: str | Scenario = "approach",
                 control_period_s: float = DEFAULT_CONTROL_PERIOD_S, seed: int | None = None,
                 flight_mode: str = DEFAULT_FLIGHT_MODE):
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
        self.target = Target()
        self.rng = np.random.default_rng(seed)
        self.steps = 0
        self.draw: ScenarioDraw | None = None  # this flight's draw of the scenario
        self.start: InitialConditions | None = None
        self.state: WorldState | None = None
        self._loops: JsbsimLoops | None = None  # built on the first use of the stabilised mode
        self.flight_mode = MANUAL
        self.set_flight_mode(flight_mode)

    @property
    def time_s(self) -> float:
        # Counted in whole frames, so that the clock never drifts from JSBSim's.
        return self.steps * self.frames_per_step / self.fdm.frame_rate_hz

    @property
    def trim(self) -> TrimResult | None:
        return self.fdm.trim

    @property
    def drawn(self) -> dict[str, float | int | str]:
        """What this flight drew: field -> value, segment lists -> the chosen option's name
        (empty for a scenario without ranges), for reports to group episodes by."""
        return {} if self.draw is None else self.draw.values

    def reset(self, seed: int | None = None, noise_scale: float = 0.0,
              alt_offset_m: float = 0.0) -> WorldState:
        """Start a flight: draw the scenario (``World.drawn``), then the start noise; the
        own-ship trimmed at the drawn start plus noise, in the drawn air; the target placed
        from the drawn start.

        ``alt_offset_m`` shifts the own-ship's start altitude (the paper's Experiment 4).
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        draw = self.scenario.draw(self.rng)  # ranges and choices first, then the noise
        start = self.scenario.sample_start(self.rng, noise_scale, draw.own_ship)
        if alt_offset_m:
            start = dataclasses.replace(start, alt_m=start.alt_m + alt_offset_m)
        self.draw, self.start = draw, start
        if self._loops is not None:
            self._loops.disengage()  # the trim flies the surfaces itself
        own = self.fdm.reset(start, atmosphere=draw.atmosphere)
        t = draw.target  # placed from the drawn start, before the noise
        target = self.target.reset(t.lat_deg, t.lon_deg, t.alt_m, t.heading_rad, t.speed_mps,
                                   flight=t.segments, envelope=t.envelope)
        self.steps = 0
        self.state = WorldState(0.0, own, target)
        if self.flight_mode == STABILISED:
            self._loops.engage()
        return self.state

    def set_flight_mode(self, mode: str) -> None:
        """Fly the next steps in ``mode`` ("manual" or "stabilised"); a change restarts the inner loops.

        Raises ``mavlink_defs.flight_modes.UnknownFlightMode`` for another name, and
        ``sitl.errors.StabilisedModeUnavailable`` for an aircraft without a stabilised.toml."""
        check_flight_mode(mode)
        if mode == STABILISED and self._loops is None:
            self._loops = JsbsimLoops(self.fdm, load_gains(self.fdm.aircraft_xml))
        if mode != self.flight_mode and self._loops is not None:
            if mode == STABILISED:
                self._loops.engage()
            else:
                self._loops.disengage()
        self.flight_mode = mode

    @property
    def loops(self) -> JsbsimLoops | None:
        """The stabilised mode's loops inside JSBSim (None before the mode was first used)."""
        return self._loops

    def step(self, controls: Controls) -> WorldState:
        """Hold ``controls`` for one control period; own-ship and target advance together. In the
        stabilised mode they are targets, flown by the inner loops at every frame of the period."""
        if self.flight_mode == MANUAL:
            own = self.fdm.step(controls, self.frames_per_step)
        else:  # the loops fly the frames inside JSBSim
            self._loops.hold(controls)
            self.fdm.run(self.frames_per_step)
            own = self.fdm.state()
        target = self.target.step(self.control_period_s)
        self.steps += 1
        self.state = WorldState(self.time_s, own, target)
        return self.state

    def handover(self) -> None:
        """The mission phase changed (Module #1 -> #2): the target starts its after-handover
        segments (their times count from now); without them it flies on as it was."""
        after = None if self.draw is None else self.draw.target.after_handover
        if after is not None:
            self.target.restart(after)

