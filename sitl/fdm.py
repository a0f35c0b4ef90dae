"""JSBSim wrapper: load an aircraft by name, set initial conditions, trim, step, read state.

JSBSim speaks feet and degrees; everything that leaves this module is SI
(:class:`~sitl.state.AircraftState`). The conversion happens here, once.

Quiet by construction: ``JSBSIM_DEBUG=0`` is set before jsbsim is imported, JSBSim's
console output during load and trim is captured (and quoted in our errors), and every
file output goes to /dev/null, so shipped models that would write CSV files write nothing.
"""
from __future__ import annotations

import contextlib
import ctypes
import difflib
import math
import io
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("JSBSIM_DEBUG", "0")  # before the first FGFDMExec: no banner

import jsbsim  # noqa: E402

from modpilot.aircraft import AIRCRAFT_DIR  # noqa: E402

from .atmosphere import Atmosphere, enter_air_mass, gust_nodes, start_turbulence, still_air  # noqa: E402
from .errors import (  # noqa: E402
    AircraftLoadError,
    InitialConditionError,
    NonFiniteStateError,
    TrimError,
    UnknownAircraftError,
)
from .state import FT_TO_M, M_TO_FT, AircraftState, LoopSample  # noqa: E402

FRAME_RATE_HZ = 120
_LIBC = ctypes.CDLL(None)


def _jsbsim_root() -> Path:
    """The jsbsim wheel's data folder (aircraft/, engine/, systems/): beside its module."""
    try:
        return Path(jsbsim.get_default_root_dir())
    except OSError:  # jsbsim looks for itself in site.getsitepackages(): not there when on a .pth path
        return Path(jsbsim.__file__).resolve().parent


JSBSIM_ROOT = _jsbsim_root()


# --------------------------------------------------------------------------- catalogue
def available_aircraft() -> dict[str, Path]:
    """Every loadable aircraft: modpilot's own first, then those the jsbsim wheel ships."""
    found: dict[str, Path] = {}
    for root in (AIRCRAFT_DIR, JSBSIM_ROOT / "aircraft"):
        for folder in sorted(p for p in root.iterdir() if p.is_dir()):
            xml = folder / f"{folder.name}.xml"
            if xml.is_file() and folder.name not in found:
                found[folder.name] = xml
    return found


def resolve_aircraft(name: str) -> Path:
    """The XML file of aircraft ``name`` (or a path to an aircraft XML file of one's own).

    An unknown name lists the ones available, with the closest matches first.
    """
    if name.endswith(".xml"):
        path = Path(name).resolve()
        if not path.is_file():
            raise AircraftLoadError(str(path), "no such file")
        return path
    catalogue = available_aircraft()
    if name in catalogue:
        return catalogue[name]
    names = list(catalogue)
    raise UnknownAircraftError(name, names, difflib.get_close_matches(name, names, n=3))


@contextlib.contextmanager
def _captured_console():
    """Capture what JSBSim writes to the console while the block runs.

    JSBSim's C++ code writes to file descriptors 1 and 2, and its Python binding may route
    messages through ``sys.stdout``/``sys.stderr``: both paths are captured. Yields a list
    that receives the captured text when the block ends.
    """
    out: list[str] = []
    python_side = io.StringIO()
    with tempfile.TemporaryFile(mode="w+b") as sink:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(python_side), contextlib.redirect_stderr(python_side):
                yield out
        finally:
            _LIBC.fflush(None)  # C++ cout shares C stdio's buffer: empty it into the sink
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            out.append(sink.read().decode(errors="replace") + python_side.getvalue())


# --------------------------------------------------------------------------- inputs
@dataclass(frozen=True, slots=True)
class Controls:
    """The four normalised pilot controls, in JSBSim's (and FlightGear's) convention.

    ``aileron_norm`` +1 = stick right (roll right); ``elevator_norm`` +1 = stick forward
    (nose down); ``rudder_norm`` +1 = right pedal (nose right); ``throttle_norm`` 0 idle
    .. 1 full, applied to every engine. Values outside the range are clipped.
    """

    aileron_norm: float = 0.0
    elevator_norm: float = 0.0
    rudder_norm: float = 0.0
    throttle_norm: float = 0.5


def check_controls(controls: Controls) -> None:
    """Raise ValueError naming the first control that is not a finite number."""
    if not math.isfinite(controls.aileron_norm + controls.elevator_norm + controls.rudder_norm
                         + controls.throttle_norm):  # one test on the hot path
        for name in controls.__dataclass_fields__:
            if not math.isfinite(getattr(controls, name)):
                raise ValueError(f"control {name}={getattr(controls, name)!r}: expected a finite number")


@dataclass(frozen=True, slots=True)
class InitialConditions:
    """Where and how a flight starts. Trim (if asked) finds throttle, pitch trim and alpha.

    The ``d*`` fields are applied *after* trim, to start slightly off the trimmed state
    (the paper's initial-condition noise on u, v, w and theta).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    tas_mps: float  # true airspeed to trim at (the body u of the trimmed state)
    psi_rad: float = 0.0
    theta_rad: float = 0.0  # used only when not trimming
    du_mps: float = 0.0
    dv_mps: float = 0.0
    dw_mps: float = 0.0
    dtheta_rad: float = 0.0

    def validate(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InitialConditionError(name, value, "a finite number")
        if not -90.0 <= self.lat_deg <= 90.0:
            raise InitialConditionError("lat_deg", self.lat_deg, "a latitude in [-90, 90] deg")
        if not -180.0 <= self.lon_deg <= 360.0:
            raise InitialConditionError("lon_deg", self.lon_deg, "a longitude in [-180, 360] deg")
        if not 0.0 < self.alt_m <= 30_000.0:
            raise InitialConditionError("alt_m", self.alt_m, "an altitude in (0, 30000] m")
        if not 0.0 < self.tas_mps <= 400.0:
            raise InitialConditionError("tas_mps", self.tas_mps, "an airspeed in (0, 400] m/s")
        if abs(self.theta_rad) > math.pi / 2:
            raise InitialConditionError("theta_rad", self.theta_rad, "a pitch in [-pi/2, pi/2]")


@dataclass(frozen=True, slots=True)
class TrimResult:
    """What JSBSim's trim settled on (the controls that hold level flight)."""

    throttle_norm: float
    pitch_trim_norm: float
    alpha_rad: float
    theta_rad: float


# JSBSim property -> (AircraftState field, scale to SI)
_STATE_PROPERTIES: tuple[tuple[str, str, float], ...] = (
    ("simulation/sim-time-sec", "time_s", 1.0),
    ("position/lat-geod-deg", "lat_deg", 1.0),
    ("position/long-gc-deg", "lon_deg", 1.0),
    ("position/h-sl-ft", "alt_m", FT_TO_M),
    ("velocities/v-north-fps", "vn_mps", FT_TO_M),
    ("velocities/v-east-fps", "ve_mps", FT_TO_M),
    ("velocities/v-down-fps", "vd_mps", FT_TO_M),
    ("velocities/u-fps", "u_mps", FT_TO_M),
    ("velocities/v-fps", "v_mps", FT_TO_M),
    ("velocities/w-fps", "w_mps", FT_TO_M),
    ("attitude/phi-rad", "phi_rad", 1.0),
    ("attitude/theta-rad", "theta_rad", 1.0),
    ("attitude/psi-rad", "psi_rad", 1.0),
    ("velocities/p-rad_sec", "p_rps", 1.0),
    ("velocities/q-rad_sec", "q_rps", 1.0),
    ("velocities/r-rad_sec", "r_rps", 1.0),
    ("velocities/vt-fps", "tas_mps", FT_TO_M),
)  # in AircraftState's field order; alpha_rad and beta_rad are computed
# What the inner loops read each frame (loop_sample): attitude and rates (rad, rad/s), the body
# side velocity and true airspeed (ft/s) for the sideslip, the density (slug/ft^3) for q.
_LOOP_PROPERTIES = ("attitude/phi-rad", "attitude/theta-rad", "velocities/p-rad_sec", "velocities/q-rad_sec",
                    "velocities/r-rad_sec", "velocities/v-fps", "velocities/vt-fps", "atmosphere/rho-slugs_ft3")
PSF_TO_PA = 47.880258980336  # lbf/ft^2 -> N/m^2
_FIELDS = [field for _, field, _ in _STATE_PROPERTIES]
assert _FIELDS == list(AircraftState.field_names())[: len(_FIELDS)]
_PSI, _U, _TAS = _FIELDS.index("psi_rad"), _FIELDS.index("u_mps"), _FIELDS.index("tas_mps")
_TWO_PI = 2.0 * math.pi


class FlightDynamics:
    """One JSBSim aircraft. Load once, then ``reset`` per flight and ``step`` per control period."""

    def __init__(self, aircraft: str = "uav_type1", frame_rate_hz: int = FRAME_RATE_HZ):
        xml = resolve_aircraft(aircraft)
        self.aircraft = xml.stem
        self.aircraft_xml = str(xml)  # the file loaded (its folder holds the aircraft's other config)
        self.frame_rate_hz = frame_rate_hz
        with _captured_console() as console:
            self._exec = jsbsim.FGFDMExec(str(JSBSIM_ROOT))
            self._exec.set_aircraft_path(str(xml.parent.parent))
            self._exec.set_engine_path(str(JSBSIM_ROOT / "engine"))
            self._exec.set_systems_path(str(JSBSIM_ROOT / "systems"))
            try:
                loaded = self._exec.load_model(xml.stem)
            except Exception as exc:  # jsbsim raises on malformed XML
                loaded, error = False, str(exc)
            else:
                error = ""
        if not loaded:
            reason = (error + "\n" + console[0]).strip() or "load_model returned False"
            raise AircraftLoadError(str(xml), reason)

        # Models with <output> elements (global5000, c172x) would write CSV files into the
        # working folder: send each of them to /dev/null.
        for index in range(64):
            if not self._exec.set_output_filename(index, os.devnull):
                break
        self._exec.set_dt(1.0 / frame_rate_hz)
        propulsion = self._exec.get_propulsion()
        self.num_engines = propulsion.get_num_engines()
        manager = self._exec.get_property_manager()
        self._tank_full_lbs = []  # the contents each tank starts with, refilled at every reset
        while manager.hasNode(f"propulsion/tank[{len(self._tank_full_lbs)}]/contents-lbs"):
            self._tank_full_lbs.append(self._exec[f"propulsion/tank[{len(self._tank_full_lbs)}]/contents-lbs"])
        self._state_nodes = [(manager.get_node(p, False), f, s) for p, f, s in _STATE_PROPERTIES]
        self._state_reads = [(node, scale) for node, _, scale in self._state_nodes]
        self._aero_angles = (manager.get_node("aero/alpha-rad", False), manager.get_node("aero/beta-rad", False))
        self._qbar = manager.get_node("aero/qbar-psf", False)
        self._loop_nodes = [manager.get_node(p, False) for p in _LOOP_PROPERTIES]
        self._gust_nodes = gust_nodes(manager)
        self._time_node = manager.get_node("simulation/sim-time-sec", False)
        self.atmosphere = Atmosphere()
        self._aileron = manager.get_node("fcs/aileron-cmd-norm", False)
        self._elevator = manager.get_node("fcs/elevator-cmd-norm", False)
        self._rudder = manager.get_node("fcs/rudder-cmd-norm", False)
        self._throttles = [
            manager.get_node(f"fcs/throttle-cmd-norm[{i}]", False) for i in range(self.num_engines)
        ]
        # Initialise once, quietly: shipped models complain here about properties their
        # <output> sections name and about the disabled output file, once.
        with _captured_console():
            self._exec.run_ic()
            self._exec.run()
        self.trim: TrimResult | None = None
        self._moving_air = False

    # ----------------------------------------------------------------- episode start
    def reset(self, ic: InitialConditions, trim: bool = True,
              atmosphere: Atmosphere | None = None) -> AircraftState:
        """Start a flight at ``ic``: gear up, tanks full, engines running, controls zero, trimmed.

        Trimmed in still air, then put into ``atmosphere`` (wind, turbulence, gusts:
        ``sitl.atmosphere``). Reuses the loaded model (``reset_to_initial_conditions``),
        never a new FGFDMExec.
        """
        ic.validate()
        self.atmosphere = atmosphere or Atmosphere()
        self._moving_air = False
        # Shipped models with <output> elements (global5000) report their disabled CSV
        # output on every reset; keep the console clean.
        with _captured_console():
            self._reset(ic, trim)
            self._enter_atmosphere(self.atmosphere)
        return self.state()

    def _reset(self, ic: InitialConditions, trim: bool) -> None:
        x = self._exec
        # JSBSim's IC setters convert through each other (geodetic <-> geocentric, body <->
        # local axes), so one pass leaves traces of the previous flight's IC in the last
        # bits; a second pass removes most of them. What remains (~1e-15 relative, from
        # the IC's derived wind, which no property can zero) means that a flight after a
        # different flight agrees with a fresh one to ~1e-9, while the same sequence of
        # resets on a fresh model is reproduced bit for bit.
        for _ in range(2):
            x["ic/h-sl-ft"] = ic.alt_m * M_TO_FT
            x["ic/lat-geod-deg"] = ic.lat_deg
            x["ic/long-gc-deg"] = ic.lon_deg
            x["ic/vw-mag-fps"] = 0.0  # still air
            x["ic/vw-dir-deg"] = 0.0
            x["ic/psi-true-deg"] = math.degrees(ic.psi_rad)
            x["ic/theta-deg"] = 0.0 if trim else math.degrees(ic.theta_rad)
            x["ic/phi-deg"] = 0.0
            x["ic/u-fps"] = ic.tas_mps * M_TO_FT
            for name in ("ic/v-fps", "ic/w-fps", "ic/p-rad_sec", "ic/q-rad_sec", "ic/r-rad_sec"):
                x[name] = 0.0
        self._neutral_controls()
        for _ in range(2):  # the same sequence whatever flew before
            x.reset_to_initial_conditions(0)
            self._still_air()
        self._neutral_controls()  # the reset ran the FCS once: start from zero again
        x["propulsion/set-running"] = -1  # all engines running
        self.trim = self._trim(ic) if trim else None
        if trim and (ic.du_mps or ic.dv_mps or ic.dw_mps or ic.dtheta_rad):
            # Start off the trimmed state by the noise; the controls stay at trim.
            # Attitude first, body velocities last: a body-velocity write keeps the IC's
            # wind, an attitude write after it would turn rounding into a wind.
            u = x["velocities/u-fps"] + ic.du_mps * M_TO_FT
            v = x["velocities/v-fps"] + ic.dv_mps * M_TO_FT
            w = x["velocities/w-fps"] + ic.dw_mps * M_TO_FT
            x["ic/theta-rad"] = x["attitude/theta-rad"] + ic.dtheta_rad
            x["ic/phi-rad"] = x["attitude/phi-rad"]
            x["ic/u-fps"], x["ic/v-fps"], x["ic/w-fps"] = u, v, w
            x.run_ic()
            self._still_air()

    def _still_air(self) -> None:
        still_air(self._exec)

    def _enter_atmosphere(self, atmosphere: Atmosphere) -> None:
        """After the still-air trim: the wind, then turbulence and the gust schedule."""
        if atmosphere.wind_north_mps or atmosphere.wind_east_mps:
            enter_air_mass(self._exec, atmosphere)
        if atmosphere.turbulence is not None:
            start_turbulence(self._exec, atmosphere.turbulence)
        self._moving_air = not atmosphere.still

    def _neutral_controls(self) -> None:
        x = self._exec
        for name in ("aileron", "elevator", "rudder", "pitch-trim", "roll-trim", "yaw-trim"):
            x[f"fcs/{name}-cmd-norm"] = 0.0
        for node in self._throttles:
            node.set_double_value(0.5)
        x["gear/gear-cmd-norm"] = 0.0  # a clean cruise: gear up
        x["gear/gear-pos-norm"] = 0.0
        for i, full in enumerate(self._tank_full_lbs):  # fuel carries over between resets
            x[f"propulsion/tank[{i}]/contents-lbs"] = full

    def _trim(self, ic: InitialConditions) -> TrimResult:
        x = self._exec
        with _captured_console() as console:
            try:
                x["simulation/do_simple_trim"] = 1  # full trim: throttle, pitch trim, alpha
            except Exception as exc:  # jsbsim.TrimFailureError
                failure = str(exc) or type(exc).__name__
            else:
                failure = ""
        if failure:
            raise TrimError(
                f"{self.aircraft} does not trim at {ic.alt_m:.0f} m, {ic.tas_mps:.1f} m/s: "
                f"{failure} {console[0].strip()[-300:]}"
            )
        # Keep the lateral trim as trim, so that zero stick and pedal stay trimmed.
        x["fcs/roll-trim-cmd-norm"] = x["fcs/aileron-cmd-norm"]
        x["fcs/yaw-trim-cmd-norm"] = x["fcs/rudder-cmd-norm"]
        x["fcs/aileron-cmd-norm"] = 0.0
        x["fcs/rudder-cmd-norm"] = 0.0
        return TrimResult(
            throttle_norm=x["fcs/throttle-cmd-norm[0]"],
            pitch_trim_norm=x["fcs/pitch-trim-cmd-norm"],
            alpha_rad=x["aero/alpha-rad"],
            theta_rad=x["attitude/theta-rad"],
        )

    # ----------------------------------------------------------------- stepping
    def step(self, controls: Controls, frames: int) -> AircraftState:
        """Hold ``controls`` for ``frames`` JSBSim frames and return the state after them."""
        self.hold(controls)
        self.run(frames)
        return self.state()

    def hold(self, controls: Controls) -> None:
        """Set the controls that the next frames fly (clipped to their ranges; NaN is an error)."""
        check_controls(controls)
        aileron, elevator = controls.aileron_norm, controls.elevator_norm
        rudder, throttle = controls.rudder_norm, controls.throttle_norm
        self._aileron.set_double_value(min(1.0, max(-1.0, aileron)))
        self._elevator.set_double_value(min(1.0, max(-1.0, elevator)))
        self._rudder.set_double_value(min(1.0, max(-1.0, rudder)))
        self.hold_throttle(throttle)

    def hold_surfaces(self, aileron_norm: float, elevator_norm: float, rudder_norm: float) -> None:
        """Set the three surface commands (each already in [-1, 1]: an inner loop's output) and keep the
        throttle: the per-frame path of ``sitl.stabilised``, without :meth:`hold`'s checks."""
        self._aileron.set_double_value(aileron_norm)
        self._elevator.set_double_value(elevator_norm)
        self._rudder.set_double_value(rudder_norm)

    def hold_throttle(self, throttle_norm: float) -> None:
        """Set every engine's throttle command, clipped to [0, 1] (a finite number: the caller checked)."""
        throttle = min(1.0, max(0.0, throttle_norm))
        for node in self._throttles:
            node.set_double_value(throttle)

    def node(self, prop: str):
        """JSBSim's node of property ``prop`` (``jsbsim.FGPropertyNode``: get/set_double_value), or None
        when the model has no such property: for code that reads or writes it at every step."""
        manager = self._exec.get_property_manager()
        return manager.get_node(prop, False) if manager.hasNode(prop) else None

    def run(self, frames: int) -> None:
        """Fly ``frames`` JSBSim frames with the controls held (and the gust schedule, if any)."""
        if self.atmosphere.gusts is None:
            run = self._exec.run
            for _ in range(frames):
                run()
        else:
            self._run_with_gusts(frames)

    def loop_sample(self) -> LoopSample:
        """What inner loops read each frame (``sitl.stabilised``): attitude, rates, sideslip to the
        air, true airspeed and dynamic pressure, SI. Cheaper than :meth:`state` (no position).

        Sideslip and dynamic pressure are computed from the body velocities and the density as
        :meth:`state` computes its angles in still air, so the first frame after a reset reads no
        value left by the previous flight; in moving air the body velocities are relative to the
        ground, and JSBSim's own air-relative ``aero/beta-rad`` and ``aero/qbar-psf`` are read.
        """
        phi, theta, p, q, r, v, vt, rho = [node.get_double_value() for node in self._loop_nodes]
        if self._moving_air:
            beta, qbar_psf = self._aero_angles[1].get_double_value(), self._qbar.get_double_value()
        else:
            beta = math.asin(max(-1.0, min(1.0, v / vt))) if vt > 0.0 else 0.0
            qbar_psf = 0.5 * rho * vt * vt
        return LoopSample(phi, theta, p, q, r, beta, vt * FT_TO_M, qbar_psf * PSF_TO_PA)

    def _run_with_gusts(self, frames: int) -> None:
        gusts, run = self.atmosphere.gusts, self._exec.run
        peak = (gusts.north_mps * M_TO_FT, gusts.east_mps * M_TO_FT, gusts.down_mps * M_TO_FT)
        for _ in range(frames):
            factor = gusts.factor(self._time_node.get_double_value())
            for node, value in zip(self._gust_nodes, peak):
                node.set_double_value(factor * value)
            run()

    def state(self) -> AircraftState:
        """The current state in SI units; raises :class:`NonFiniteStateError` on NaN/inf."""
        v = [node.get_double_value() * scale for node, scale in self._state_reads]
        if not math.isfinite(sum(v)):  # NaN and inf survive a sum: one test on the hot path
            for (_, name, _), value in zip(self._state_nodes, v):
                if not math.isfinite(value):
                    raise NonFiniteStateError(name, value, self._exec["simulation/sim-time-sec"])
        v[_PSI] %= _TWO_PI  # JSBSim reports 2*pi for due north at times
        if self._moving_air:  # u, v, w are relative to the ground; the angles to the air
            return AircraftState(*v, *(node.get_double_value() for node in self._aero_angles))
        # In still air the aerodynamic angles follow from the body velocities; computing
        # them here keeps the reset's first state free of the previous flight's values.
        u, vb, w, tas = v[_U], v[_U + 1], v[_U + 2], v[_TAS]
        beta = math.asin(max(-1.0, min(1.0, vb / tas))) if tas > 0.0 else 0.0
        return AircraftState(*v, math.atan2(w, u), beta)

    def __getitem__(self, prop: str) -> float:
        """Read any JSBSim property (for flight tests and diagnostics)."""
        return self._exec[prop]

    def __setitem__(self, prop: str, value: float) -> None:
        """Write any JSBSim property (for diagnostics and fault injection in tests)."""
        self._exec[prop] = value
