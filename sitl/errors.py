"""Typed errors of the simulated world. Each says what was wrong and what was expected."""


class SitlError(Exception):
    """Base class of every error raised by ``sitl``."""


class UnknownAircraftError(SitlError, ValueError):
    """An aircraft name that neither modpilot nor the jsbsim package provides."""

    def __init__(self, name: str, available: list[str], suggestions: list[str]):
        self.name = name
        self.available = available
        hint = f" Did you mean {', '.join(repr(s) for s in suggestions)}?" if suggestions else ""
        super().__init__(
            f"unknown aircraft {name!r}.{hint} Available: {', '.join(available)}"
        )


class AircraftLoadError(SitlError):
    """JSBSim could not load an aircraft definition file."""

    def __init__(self, path: str, reason: str):
        self.path = path
        super().__init__(f"JSBSim could not load aircraft file {path}: {reason}")


class InitialConditionError(SitlError, ValueError):
    """An initial condition outside the flight envelope (or not a number)."""

    def __init__(self, field: str, value: float, expected: str):
        self.field = field
        self.value = value
        super().__init__(f"initial condition {field}={value!r} is invalid: expected {expected}")


class TrimError(SitlError):
    """JSBSim's trim did not converge for the requested flight condition."""


class NonFiniteStateError(SitlError, FloatingPointError):
    """The flight model produced NaN or infinity: the simulation cannot go on."""

    def __init__(self, field: str, value: float, time_s: float):
        self.field = field
        self.time_s = time_s
        super().__init__(f"non-finite state {field}={value!r} at sim time {time_s:.3f} s")


class ScenarioError(SitlError, ValueError):
    """A scenario file with a missing, unknown or mistyped field."""


class LinkError(ScenarioError):
    """A link specification (``[link]``) with a missing, unknown, mistyped or out-of-range field."""


class StabilisedModeUnavailable(SitlError, ValueError):
    """The stabilised flight mode was asked of an aircraft without limits and gains (no stabilised.toml)."""


class StabiliserConfigError(SitlError, ValueError):
    """A stabilised.toml with a missing, unknown or mistyped field."""
