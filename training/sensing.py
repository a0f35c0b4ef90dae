"""What the pilot observes: telemetry with noise and delay, as a real link would give it.

The training env and the evaluation build the pilot's observation from the world's
*true* state, while missions are judged on it. A :class:`SensorModel` puts a link between
the two: each agent step the pilot sees the states of ``delay_steps`` steps ago (one step
= 0.2 s: telemetry queued behind a slow link or a slow autopilot loop), with white noise
on what a GNSS/INS and the target's ADS-B report would carry (position, velocity,
attitude, body rates). Judging stays on the true state: a pilot fooled by its sensors
fails for real.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from modpilot.sitl.state import AircraftState
from modpilot.sitl.target import offset_lat_lon_deg


@dataclass(frozen=True)
class SensorModel:
    """Noise (1 sigma, white, per agent step) and delay of the pilot's telemetry. All zero: perfect."""

    delay_steps: int = 0  # the pilot sees the state of this many agent steps ago
    position_noise_m: float = 0.0  # own-ship horizontal position (GNSS)
    altitude_noise_m: float = 0.0  # own-ship altitude
    velocity_noise_mps: float = 0.0  # own-ship NED velocity, each axis
    attitude_noise_deg: float = 0.0  # own-ship roll, pitch, heading
    rate_noise_deg_s: float = 0.0  # own-ship body rates
    target_position_noise_m: float = 0.0  # the target's reported position, horizontal and vertical
    target_velocity_noise_mps: float = 0.0  # the target's reported NED velocity

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0 or not math.isfinite(value):
                raise ValueError(f"sensor {f.name}={value!r}: expected a finite number >= 0")
        if int(self.delay_steps) != self.delay_steps:
            raise ValueError(f"sensor delay_steps={self.delay_steps!r}: expected a whole number of agent steps")

    @property
    def perfect(self) -> bool:
        return all(getattr(self, f.name) == 0 for f in fields(self))

    @classmethod
    def from_dict(cls, data: dict, where: str = "sensor") -> "SensorModel":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {unknown}; expected among {sorted(known)}")
        return cls(**data)


# GNSS / INS own-ship and ADS-B target grade, 1 sigma per 0.2 s step (the generalist suite's
# "noisy telemetry" condition flies exactly this)
LINK_GRADE = SensorModel(position_noise_m=3.0, altitude_noise_m=5.0, velocity_noise_mps=0.3, attitude_noise_deg=0.5,
                         rate_noise_deg_s=0.5, target_position_noise_m=30.0, target_velocity_noise_mps=1.0)


@dataclass(frozen=True)
class SensorFamily:
    """Telemetry drawn per training episode (``modpilot train --sensor-mix``): perfect, late, noisy.

    Each episode draws its delay from ``delay_steps`` (uniformly) and, with probability
    ``noise_share``, noise of ``grade`` scaled by a factor drawn from U(0, ``noise_scale_max``):
    a family around the link a real vehicle has, not one setting, so that a pilot trained on
    it is judged on conditions it never saw exactly.
    """

    delay_steps: tuple[int, ...] = (0, 0, 1, 2, 3)
    noise_share: float = 0.5
    noise_scale_max: float = 1.5
    grade: SensorModel = LINK_GRADE

    def draw(self, rng: np.random.Generator) -> SensorModel:
        delay = int(self.delay_steps[int(rng.integers(len(self.delay_steps)))])
        k = float(rng.uniform(0.0, self.noise_scale_max)) if rng.random() < self.noise_share else 0.0
        scaled = {f.name: getattr(self.grade, f.name) * k for f in fields(SensorModel) if f.name != "delay_steps"}
        return SensorModel(delay_steps=delay, **scaled)


class Sensor:
    """The link from the true states to what the pilot sees, for one flight."""

    def __init__(self, model: SensorModel, rng: np.random.Generator):
        self.model, self.rng = model, rng
        self._queue: deque[tuple[AircraftState, AircraftState]] = deque(maxlen=int(model.delay_steps) + 1)

    def reset(self, own: AircraftState, target: AircraftState) -> tuple[AircraftState, AircraftState]:
        """A new flight: the history is the start (the pilot cannot see before it)."""
        self._queue.clear()
        return self.observe(own, target)

    def observe(self, own: AircraftState, target: AircraftState) -> tuple[AircraftState, AircraftState]:
        self._queue.append((own, target))
        own, target = self._queue[0]  # delay_steps old once the queue is full
        if self.model.perfect:
            return own, target
        return self._noisy_own(own), self._noisy_target(target)

    def _moved(self, s: AircraftState, sigma_h_m: float, sigma_v_m: float) -> dict:
        n, e, up = self.rng.normal(0.0, 1.0, 3)
        lat, lon = offset_lat_lon_deg(s.lat_deg, s.lon_deg, s.alt_m, n * sigma_h_m, e * sigma_h_m)
        return {"lat_deg": lat, "lon_deg": lon, "alt_m": s.alt_m + up * sigma_v_m}

    def _velocity(self, s: AircraftState, sigma_mps: float) -> dict:
        dn, de, dd = self.rng.normal(0.0, sigma_mps, 3)
        return {"vn_mps": s.vn_mps + dn, "ve_mps": s.ve_mps + de, "vd_mps": s.vd_mps + dd}

    def _noisy_own(self, s: AircraftState) -> AircraftState:
        m = self.model
        att = np.radians(self.rng.normal(0.0, m.attitude_noise_deg, 3)) if m.attitude_noise_deg else np.zeros(3)
        rate = np.radians(self.rng.normal(0.0, m.rate_noise_deg_s, 3)) if m.rate_noise_deg_s else np.zeros(3)
        return s._replace(
            **self._moved(s, m.position_noise_m, m.altitude_noise_m), **self._velocity(s, m.velocity_noise_mps),
            phi_rad=s.phi_rad + att[0], theta_rad=s.theta_rad + att[1],
            psi_rad=(s.psi_rad + att[2]) % (2 * math.pi),
            p_rps=s.p_rps + rate[0], q_rps=s.q_rps + rate[1], r_rps=s.r_rps + rate[2])

    def _noisy_target(self, s: AircraftState) -> AircraftState:
        m = self.model
        return s._replace(**self._moved(s, m.target_position_noise_m, m.target_position_noise_m),
                          **self._velocity(s, m.target_velocity_noise_mps))
