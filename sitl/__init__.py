"""The simulated world (JSBSim own-ship, kinematic target, one clock) and, later, the MAVLink vehicle."""
from .atmosphere import Atmosphere, Gusts, Turbulence
from .errors import (
    AircraftLoadError,
    InitialConditionError,
    LinkError,
    NonFiniteStateError,
    ScenarioError,
    SitlError,
    StabilisedModeUnavailable,
    StabiliserConfigError,
    TrimError,
    UnknownAircraftError,
)
from .fdm import Controls, FlightDynamics, InitialConditions, TrimResult, available_aircraft
from .link_model import GRADE, Link, LinkModel, LinkNoise
from .link_spec import LinkFamily, load_link, parse_link
from .scenario import (Scenario, ScenarioDraw, TargetStart, available_scenarios, load_scenario,
                       parse_scenario, scenario_data)
from .stabilised import JsbsimLoops, Stabiliser, StabiliserGains, load_gains
from .state import AircraftState, LoopSample
from .target import Envelope, Manoeuvre, Segment, Target
from .world import World, WorldState

__all__ = [
    "AircraftLoadError", "AircraftState", "Atmosphere", "Controls", "Envelope", "FlightDynamics", "GRADE",
    "Gusts", "InitialConditionError", "InitialConditions", "Link", "LinkError", "LinkFamily", "LinkModel",
    "LinkNoise", "Manoeuvre", "NonFiniteStateError",
    "LoopSample", "Scenario", "ScenarioDraw", "ScenarioError", "Segment", "SitlError", "StabilisedModeUnavailable",
    "JsbsimLoops", "Stabiliser", "StabiliserConfigError", "StabiliserGains", "Target", "TargetStart",
    "TrimError", "TrimResult", "Turbulence", "UnknownAircraftError", "World", "WorldState",
    "available_aircraft", "available_scenarios", "load_gains", "load_link", "load_scenario", "parse_link",
    "parse_scenario", "scenario_data",
]
