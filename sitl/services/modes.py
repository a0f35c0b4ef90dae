"""The own-ship's modes as a service: which it flies, and the answer to a mode request.

The modes: the flight modes (``mavlink_defs.flight_modes``: manual, stabilised) and AUTO (its plan,
``sitl.plan``: accepted only with a plan stored, DENIED otherwise).

A request (MAV_CMD_DO_SET_MODE param1 / param2, or the SET_MODE message's base_mode /
custom_mode) is decoded by ``mavlink_defs.modes.requested_mode``: ACCEPTED for a mode this
vehicle flies, DENIED for anything else -- a custom_mode no mode has, FAILSAFE or TARGET (states,
not selectable), a mode switched off with ``--modes``, or a base_mode without
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (MAV_RESULT_DENIED: the command is supported, its parameters
are not). The vehicle keeps the mode in force (``sitl.control``).
"""
from __future__ import annotations

from modpilot.mavlink_defs.flight_modes import AUTO, DEFAULT_FLIGHT_MODE, STABILISED, check_flight_mode
from modpilot.mavlink_defs.modes import requested_mode

from ..stabilised import StabilisedModeUnavailable, config_path, has_stabilised_mode


def vehicle_modes(aircraft: str, asked: tuple[str, ...] | None) -> tuple[str, ...]:
    """The modes a vehicle of ``aircraft`` flies: ``asked`` (``--modes``; checked), or with None
    every mode the aircraft has (stabilised and auto only with a stabilised.toml: a plan's items are
    flown through the stabilised mode's loops). MANUAL is always one."""
    if asked is None:
        stabilised = has_stabilised_mode(aircraft)
        return (DEFAULT_FLIGHT_MODE,) + ((STABILISED, AUTO) if stabilised else ())
    modes = tuple(dict.fromkeys(m if m == AUTO else check_flight_mode(m) for m in asked))
    if DEFAULT_FLIGHT_MODE not in modes:
        raise ValueError(f"modes {list(asked)}: expected {DEFAULT_FLIGHT_MODE!r} among them (the mode the "
                         "vehicle starts in)")
    if (STABILISED in modes or AUTO in modes) and not has_stabilised_mode(aircraft):
        raise StabilisedModeUnavailable(f"aircraft {aircraft!r} has no stabilised mode: expected its limits and "
                                        f"gains in {config_path(aircraft)}; fly it with --modes manual")
    return modes


class ModeService:
    """Mode requests of one vehicle that flies ``modes``."""

    def __init__(self, dialect, modes: tuple[str, ...]):
        self.d, self.modes = dialect, modes

    def request(self, base_mode: float, custom_mode: float) -> tuple[int, str | None]:
        """(MAV_RESULT, the mode to fly or None) for a request of ``base_mode`` / ``custom_mode``."""
        name = requested_mode(base_mode, custom_mode)
        if name is None or name not in self.modes:
            return self.d.MAV_RESULT_DENIED, None
        return self.d.MAV_RESULT_ACCEPTED, name

    def set_mode_ack(self, msg, result: int) -> object:
        """The answer to a SET_MODE message: COMMAND_ACK whose command is SET_MODE's message id, as
        ArduPilot answers it (SET_MODE is no command; a ground station waits for this ACK)."""
        return self.d.MAVLink_command_ack_message(self.d.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, msg.get_srcSystem(),
                                                  msg.get_srcComponent())
