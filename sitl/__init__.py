"""The simulated world (JSBSim own-ship, kinematic target, one clock) and, later, the MAVLink vehicle."""
from .errors import (
    AircraftLoadError,
    InitialConditionError,
    NonFiniteStateError,
    ScenarioError,
    SitlError,
    TrimError,
    UnknownAircraftError,
)
from .fdm import Controls, FlightDynamics, InitialConditions, TrimResult, available_aircraft
from .scenario import Scenario, available_scenarios, load_scenario
from .state import AircraftState
from .target import Manoeuvre, Target
from .world import World, WorldState

__all__ = [
    "AircraftLoadError", "AircraftState", "Controls", "FlightDynamics", "InitialConditionError",
    "InitialConditions", "Manoeuvre", "NonFiniteStateError", "Scenario", "ScenarioError",
    "SitlError", "Target", "TrimError", "TrimResult", "UnknownAircraftError", "World",
    "WorldState", "available_aircraft", "available_scenarios", "load_scenario",
]
