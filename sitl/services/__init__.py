"""The SITL autopilot's MAVLink services, each a small class that turns a request into replies.

``params`` (parameter protocol), ``commands`` (COMMAND_LONG / COMMAND_INT), ``modes`` (the flight
modes a vehicle flies, the answer to DO_SET_MODE / SET_MODE), ``missions``
(the mission protocol of an empty store), ``timesync`` (TIMESYNC), ``protocol_version``
(the PROTOCOL_VERSION message our dialect lacks), ``ftp`` (MAVFTP: every request answered as
unsupported). None of them touches a socket:
``sitl.vehicle`` sends what they return on the link the request came from.
"""
from .commands import CommandService
from .ftp import ftp_reply
from .missions import MissionService
from .modes import ModeService, vehicle_modes
from .params import Parameter, ParameterService, vehicle_parameters
from .protocol_version import protocol_version
from .timesync import timesync_reply

__all__ = ["CommandService", "MissionService", "ModeService", "Parameter", "ParameterService", "ftp_reply",
           "protocol_version", "timesync_reply", "vehicle_modes", "vehicle_parameters"]
