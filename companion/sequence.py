"""One mission sequence: the missions in order, the handover rule, the reference point, the end.

The same pure object is flown by the training env (``training.env.MissionEnv``) and by the
companion's :class:`~companion.modules.ModularPilot`, so what is trained and evaluated is
what flies the vehicle. Per flown agent step, :meth:`MissionSequence.judge` is given the
picture after that step and answers with a :class:`Verdict`:

* the active mission's judge (``companion.missions.MissionJudge``: success held, crash,
  overtake, near miss, timeout) decides on the picture;
* success of any mission but the last is a **handover**: the next mission begins, its judge
  starts from zero (it is judged from its own first flown step on), and -- for a chain of
  modules -- the x, y reference moves to where the aircraft is now (``companion.observation``:
  each module's mission begins at x = y = 0); the verdict carries the move so that the
  caller re-expresses its observation history (``ObservationStack.move_reference``);
* any other verdict of the judge ends the sequence (``termination``).

Nothing here touches a socket, a simulator or a network: it is tested on its own
(``tests/companion/test_sequence.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from .geometry import Geometry, ned_offset_m
from .missions import SUCCESS, Mission


@dataclass
class Verdict:
    """What one flown step meant for the sequence."""

    reason: str | None = None  # the end: success of the last mission or a failure (None: flying on)
    handover: bool = False  # the previous mission succeeded; the next one has begun
    moved_m: tuple[float, float] | None = None  # (north, east) of the new reference from the old one
    events: list[dict] = field(default_factory=list)


class MissionSequence:
    """The missions of a flight in order, judged step by step."""

    def __init__(self, missions: Sequence[Mission], names: Sequence[str] | None = None, *,
                 move_reference: bool = True, final_zone_m: float | None = None):
        if not missions:
            raise ValueError("a mission sequence needs at least one mission")
        steps = {m.agent_step_s for m in missions}
        if len(steps) != 1:
            raise ValueError(f"missions in sequence must share one agent step, got {sorted(steps)}")
        self.missions = list(missions)
        self.names = list(names) if names is not None else [m.name for m in missions]
        if len(self.names) != len(self.missions):
            raise ValueError(f"{len(self.names)} names for {len(self.missions)} missions")
        self.agent_step_s = steps.pop()
        self.move_reference = move_reference  # False: one network for all missions, x, y from the flight's start
        self.final_zone_m = final_zone_m  # the curriculum's zone for the last mission (None: its final goal G)
        self.begin(0.0, 0.0)

    def begin(self, ref_lat_deg: float, ref_lon_deg: float) -> None:
        """A new flight: the first mission begins here (x = y = 0)."""
        self.phase = 0
        self.phase_steps = 0  # agent steps flown in the active mission
        self.handovers = 0
        self.termination: str | None = None
        self.reference = (ref_lat_deg, ref_lon_deg)
        self.judge_ = self._judge_for(0)

    @property
    def mission(self) -> Mission:
        return self.missions[self.phase]

    @property
    def name(self) -> str:
        return self.names[self.phase]

    @property
    def last_phase(self) -> bool:
        return self.phase == len(self.missions) - 1

    @property
    def done(self) -> bool:
        return self.termination is not None

    def _judge_for(self, phase: int):
        return self.missions[phase].judge(self.final_zone_m if phase == len(self.missions) - 1 else None)

    def judge(self, g: Geometry, own_alt_m: float, own_theta_rad: float, own_psi_rad: float,
              own_lat_deg: float, own_lon_deg: float) -> Verdict:
        """The picture after one more flown step of the active mission: flying on, handover or the end."""
        if self.done:
            raise RuntimeError(f"the sequence has ended ({self.termination}); begin() a new flight")
        self.phase_steps += 1
        reason = self.judge_.update(g, own_alt_m, own_theta_rad, own_psi_rad, self.phase_steps)
        aa_deg = math.degrees(g.aspect_angle_rad)
        if reason == SUCCESS and not self.last_phase:
            verdict = Verdict(handover=True)
            verdict.events.append({"event": "handover", "from": self.name, "to": self.names[self.phase + 1],
                                   "D_m": g.distance_m, "AA_deg": aa_deg, "steps": self.phase_steps})
            self.phase += 1
            self.phase_steps = 0
            self.handovers += 1
            self.judge_ = self._judge_for(self.phase)
            if self.move_reference:  # the next module's x, y begin here (companion.observation)
                north, east, _ = ned_offset_m(*self.reference, own_alt_m, own_lat_deg, own_lon_deg, own_alt_m)
                verdict.moved_m = (north, east)
                self.reference = (own_lat_deg, own_lon_deg)
            return verdict
        if reason is None:
            return Verdict()
        self.termination = reason
        return Verdict(reason=reason, events=[{
            "event": "success" if reason == SUCCESS else "failure", "reason": reason, "module": self.name,
            "D_m": g.distance_m, "AA_deg": aa_deg, "steps": self.phase_steps}])
