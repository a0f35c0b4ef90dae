"""The link between the vehicle and its pilot: telemetry late, sparse, interrupted and noisy.

One implementation, run by the training env (``training.env``, each agent step) and by the
SITL vehicle on its companion stream (``sitl.vehicle``, each tick), so that a flight over the
wire can be degraded exactly as a training flight is. The pilot's picture changes; the world
does not: judging always uses the true state.

A :class:`LinkModel` is one flight's link, fixed numbers; ``sitl.link_spec`` draws one per
flight from ranges (the ``[link]`` table). :class:`Link` runs it: each time the receiver
gets telemetry (``observe(t_s, own, target)``, with the true states of that instant) it
returns what the pilot sees.

What the pilot sees at time ``t`` (sim time; the receiver's samples are the env's agent
steps or the SITL's ticks):

* **own-ship**: the newest own-ship sample at least ``own_delay_s`` old (an autopilot's
  estimator and the radio behind it); a new message with every sample, each with fresh noise.
* **target**: a report every ``1 / target_report_hz`` s of sim time (at 0, 1/f, 2/f, ...: the
  target's state at the newest sample at or before that instant), arriving ``target_delay_s``
  later and held until the next one arrives (ADS-B: 1-2 Hz). Its noise is drawn once, when it
  arrives, and held with it. ``target_report_hz = 0``: a report with every sample, like the
  own-ship's.
* before the first sample is old enough, the first one: the pilot cannot see before the start.
* **dropouts**: gaps in which nothing new arrives and the pilot keeps the last picture. Gaps
  of the whole link (``dropouts_per_min``) stop both aircraft, gaps of the target's reports
  (``target_dropouts_per_min``, ADS-B reception) the target alone; both come as a Poisson
  process, each gap ``dropout_s`` long (drawn per gap from ``[lo, hi]``). After a gap the
  newest report arrives at once.
* **noise**: white, 1 sigma per message: GNSS / INS on the own-ship (position, altitude, NED
  velocity, attitude, body rates), ADS-B on the target (position, NED velocity).

Delays are in seconds; a receiver sees only its samples, so the env (a sample per 0.2 s agent
step) shows a delay between two steps as the next whole step (0.3 s as 0.4 s), as the SITL in
lockstep does; the SITL in real time samples every 1/40 s.

Limits (``LIMITS``): a module sees 5 stacked frames of 0.2 s (``companion.observation``) and
fits the target's motion over 6 s of its past (``companion.guidance_gains.target_window_s``).
An own-ship delay beyond 1 s leaves no frame of the stack that shows what the module's last
commands did; a target report up to 2 s late and held up to 2 s (0.5 Hz) is at most 4 s old,
inside that window. Dropouts longer than 5 s are a lost link, the companion's watchdog's
business, not a dropout.

Random numbers: the noise comes from the generator given to :class:`Link` in the order own-ship
then target, message by message (a model of delays and noise alone draws exactly what
``training.sensing`` drew before this module existed: the same flights bit for bit); gaps come
from generators spawned from it, which draw nothing from its stream.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from .errors import LinkError
from .state import AircraftState
from .target import offset_lat_lon_deg

EPS_S = 1e-6  # sample times are sums of float periods: compare them to the microsecond
LINK_SEED_SALT = 0x5EED  # a flight's link generator: default_rng(flight seed ^ this), env and SITL alike


@dataclass(frozen=True)
class Limit:
    lo: float
    hi: float
    unit: str
    why: str

    def text(self) -> str:
        return f"{self.lo:g}..{self.hi:g} {self.unit} ({self.why})"


LIMITS: dict[str, Limit] = {
    "own_delay_s": Limit(0.0, 1.0, "s", "a module's 5 frames of 0.2 s must hold what its last commands did"),
    "target_delay_s": Limit(0.0, 2.0, "s", "a report up to 2 s late and 2 s held stays inside the 6 s a module "
                                           "fits the target's motion over"),
    "target_report_hz": Limit(0.5, 50.0, "Hz", "0: a report with every sample; else a report held at most 2 s"),
    "dropouts_per_min": Limit(0.0, 30.0, "gaps per minute", "of the whole link"),
    "target_dropouts_per_min": Limit(0.0, 30.0, "gaps per minute", "of the target's reports alone"),
    "dropout_s": Limit(0.1, 5.0, "s", "a gap longer than 5 s is a lost link: the companion's watchdog stops it"),
    "own_noise_grade": Limit(0.0, 10.0, "x the GNSS/INS grade", "1: GNSS/INS, the generalist suite's noise"),
    "target_noise_grade": Limit(0.0, 10.0, "x the ADS-B grade", "1: ADS-B, the generalist suite's noise"),
}


def _check_number(name: str, value: object, expected: str) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value < 0:
        raise LinkError(f"{name} = {value!r}: expected {expected}")


def _check_limit(name: str, value: object) -> None:
    limit = LIMITS[name]
    _check_number(f"link {name}", value, limit.text())
    if not limit.lo <= value <= limit.hi:
        raise LinkError(f"link {name} = {value!r}: expected {limit.text()}")


@dataclass(frozen=True)
class LinkNoise:
    """White noise, 1 sigma per message (the fields and units of ``training.sensing.SensorModel``)."""

    position_noise_m: float = 0.0  # own-ship horizontal position (GNSS)
    altitude_noise_m: float = 0.0  # own-ship altitude
    velocity_noise_mps: float = 0.0  # own-ship NED velocity, each axis
    attitude_noise_deg: float = 0.0  # own-ship roll, pitch, heading
    rate_noise_deg_s: float = 0.0  # own-ship body rates
    target_position_noise_m: float = 0.0  # the target's reported position, horizontal and vertical
    target_velocity_noise_mps: float = 0.0  # the target's reported NED velocity

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_number(f"link noise {f.name}", getattr(self, f.name), "a finite number >= 0")

    @property
    def silent(self) -> bool:
        return all(getattr(self, f.name) == 0 for f in fields(self))

    def scaled(self, own_grade: float, target_grade: float) -> LinkNoise:
        """This noise with the own-ship's sigmas times ``own_grade`` and the target's times ``target_grade``."""
        return LinkNoise(**{f.name: getattr(self, f.name) * (target_grade if f.name.startswith("target_")
                                                              else own_grade) for f in fields(self)})


# GNSS / INS own-ship and ADS-B target grade, 1 sigma per message (the generalist suite's
# "noisy telemetry" condition flies exactly this; training.sensing.LINK_GRADE)
GRADE = LinkNoise(position_noise_m=3.0, altitude_noise_m=5.0, velocity_noise_mps=0.3, attitude_noise_deg=0.5,
                  rate_noise_deg_s=0.5, target_position_noise_m=30.0, target_velocity_noise_mps=1.0)


@dataclass(frozen=True)
class LinkModel:
    """One flight's link (fixed numbers; ``sitl.link_spec.LinkFamily`` draws them from ranges)."""

    own_delay_s: float = 0.0  # own-ship telemetry (GLOBAL_POSITION_INT, ATTITUDE, ...) this late
    target_delay_s: float = 0.0  # the target's reports (sysid 2's GLOBAL_POSITION_INT, ADSB_VEHICLE) this late
    target_report_hz: float = 0.0  # a new target report this often, the last held in between; 0: every sample
    dropouts_per_min: float = 0.0  # gaps of the whole link, on average per minute
    target_dropouts_per_min: float = 0.0  # gaps of the target's reports alone
    dropout_s: tuple[float, float] = (0.5, 3.0)  # each gap's length, drawn per gap
    noise: LinkNoise = field(default_factory=LinkNoise)

    def __post_init__(self) -> None:
        for name in ("own_delay_s", "target_delay_s", "dropouts_per_min", "target_dropouts_per_min"):
            _check_limit(name, getattr(self, name))
        rate = self.target_report_hz
        if rate != 0:
            _check_limit("target_report_hz", rate)
        lo, hi = self.dropout_s
        for value in (lo, hi):
            _check_limit("dropout_s", value)
        if lo > hi:
            raise LinkError(f"link dropout_s = {list(self.dropout_s)!r}: expected a range [lo, hi] with lo <= hi")
        if not isinstance(self.noise, LinkNoise):
            raise LinkError(f"link noise = {self.noise!r}: expected a LinkNoise")

    @property
    def perfect(self) -> bool:
        return (self.own_delay_s == 0 and self.target_delay_s == 0 and self.target_report_hz == 0
                and self.dropouts_per_min == 0 and self.target_dropouts_per_min == 0 and self.noise.silent)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["dropout_s"] = list(self.dropout_s)
        return d


# --------------------------------------------------------------------------- the running link
class _Gaps:
    """Dropouts as a Poisson process (``per_min``), each ``length_s`` long (drawn per gap), made as time goes."""

    def __init__(self, per_min: float, length_s: tuple[float, float], rng: np.random.Generator):
        self.mean_wait_s = 60.0 / per_min
        self.length_s, self.rng = length_s, rng
        self.start_s = self.end_s = 0.0
        self._next(0.0)

    def _next(self, after_s: float) -> None:
        self.start_s = after_s + float(self.rng.exponential(self.mean_wait_s))
        self.end_s = self.start_s + float(self.rng.uniform(*self.length_s))

    def covers(self, t_s: float) -> bool:
        """Is ``t_s`` inside a gap? (Times must not go back.)"""
        while t_s >= self.end_s:
            self._next(self.end_s)
        return t_s >= self.start_s


class _Channel:
    """One aircraft's telemetry as the receiver gets it: the history, the report held, its age."""

    def __init__(self, delay_s: float, report_hz: float, noisy, gaps: list[_Gaps]):
        self.delay_s = delay_s
        self.period_s = 1.0 / report_hz if report_hz else 0.0
        self.noisy, self.gaps = noisy, gaps
        self.history: deque[tuple[float, AircraftState]] = deque()
        self.held: AircraftState | None = None
        self.sample_s = 0.0  # when the held report's state was true
        self._key: object = None

    def reset(self, t_s: float, state: AircraftState) -> AircraftState:
        self.history.clear()
        self.held, self._key = None, None
        return self.observe(t_s, state)

    def observe(self, t_s: float, state: AircraftState) -> AircraftState:
        self.history.append((t_s, state))
        if self.held is not None and any(g.covers(t_s) for g in self.gaps):
            return self.held  # a dropout: nothing new arrives
        seen_s = t_s - self.delay_s
        if self.period_s:  # the newest report made by then (made at 0, 1/f, 2/f, ...)
            seen_s = math.floor(seen_s / self.period_s + EPS_S) * self.period_s
        history = self.history
        while len(history) > 1 and history[1][0] <= seen_s + EPS_S:
            history.popleft()  # the newest sample old enough is first; the older ones are never needed again
        sample_s, sample = history[0]
        key = sample_s if self.period_s else t_s  # streamed: every sample is a new message
        if key != self._key or self.held is None:
            self._key, self.sample_s = key, sample_s
            self.held = self.noisy(sample)
        return self.held


class Link:
    """One flight's link: ``reset`` at the start, ``observe`` each time the receiver gets telemetry."""

    def __init__(self, model: LinkModel, rng: np.random.Generator):
        self.model, self.rng = model, rng
        self._perfect = model.perfect  # asked at every step: once per flight
        link_gaps, target_gaps = [], []
        if model.dropouts_per_min or model.target_dropouts_per_min:
            spawned = rng.spawn(2)  # new streams: the noise's stays what it is
            if model.dropouts_per_min:
                link_gaps.append(_Gaps(model.dropouts_per_min, model.dropout_s, spawned[0]))
            if model.target_dropouts_per_min:
                target_gaps.append(_Gaps(model.target_dropouts_per_min, model.dropout_s, spawned[1]))
        noisy = not model.noise.silent
        self._own = _Channel(model.own_delay_s, 0.0, self._noisy_own if noisy else _same, link_gaps)
        self._target = _Channel(model.target_delay_s, model.target_report_hz,
                                self._noisy_target if noisy else _same, link_gaps + target_gaps)

    def reset(self, t_s: float, own: AircraftState, target: AircraftState) -> tuple[AircraftState, AircraftState]:
        """A new flight: the history is the start (the pilot cannot see before it)."""
        return self._own.reset(t_s, own), self._target.reset(t_s, target)

    def observe(self, t_s: float, own: AircraftState, target: AircraftState) -> tuple[AircraftState, AircraftState]:
        """What the pilot sees at ``t_s``, given the true states of that instant (times never go back)."""
        if self._perfect:
            return own, target
        return self._own.observe(t_s, own), self._target.observe(t_s, target)

    def target_report_age_s(self, t_s: float) -> float:
        """How old the target's report the pilot holds is at ``t_s`` (ADSB_VEHICLE.tslc)."""
        return 0.0 if self._perfect else t_s - self._target.sample_s

    # ------------------------------------------------------------------ noise (draw order: the contract)
    def _moved(self, s: AircraftState, sigma_h_m: float, sigma_v_m: float) -> dict:
        n, e, up = self.rng.normal(0.0, 1.0, 3)
        lat, lon = offset_lat_lon_deg(s.lat_deg, s.lon_deg, s.alt_m, n * sigma_h_m, e * sigma_h_m)
        return {"lat_deg": lat, "lon_deg": lon, "alt_m": s.alt_m + up * sigma_v_m}

    def _velocity(self, s: AircraftState, sigma_mps: float) -> dict:
        dn, de, dd = self.rng.normal(0.0, sigma_mps, 3)
        return {"vn_mps": s.vn_mps + dn, "ve_mps": s.ve_mps + de, "vd_mps": s.vd_mps + dd}

    def _noisy_own(self, s: AircraftState) -> AircraftState:
        m = self.model.noise
        att = np.radians(self.rng.normal(0.0, m.attitude_noise_deg, 3)) if m.attitude_noise_deg else np.zeros(3)
        rate = np.radians(self.rng.normal(0.0, m.rate_noise_deg_s, 3)) if m.rate_noise_deg_s else np.zeros(3)
        return s._replace(
            **self._moved(s, m.position_noise_m, m.altitude_noise_m), **self._velocity(s, m.velocity_noise_mps),
            phi_rad=s.phi_rad + att[0], theta_rad=s.theta_rad + att[1],
            psi_rad=(s.psi_rad + att[2]) % (2 * math.pi),
            p_rps=s.p_rps + rate[0], q_rps=s.q_rps + rate[1], r_rps=s.r_rps + rate[2])

    def _noisy_target(self, s: AircraftState) -> AircraftState:
        m = self.model.noise
        return s._replace(**self._moved(s, m.target_position_noise_m, m.target_position_noise_m),
                          **self._velocity(s, m.target_velocity_noise_mps))


def _same(state: AircraftState) -> AircraftState:
    return state
