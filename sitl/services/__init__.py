"""The SITL autopilot's MAVLink services, each a small class that turns a request into replies.

``params`` (parameter protocol), ``commands`` (COMMAND_LONG / COMMAND_INT), ``missions``
(the mission protocol of an empty store), ``timesync`` (TIMESYNC), ``protocol_version``
(the PROTOCOL_VERSION message our dialect lacks). None of them touches a socket:
``sitl.vehicle`` sends what they return on the link the request came from.
"""
from .commands import CommandService
from .missions import MissionService
from .params import Parameter, ParameterService, vehicle_parameters
from .protocol_version import protocol_version
from .timesync import timesync_reply

__all__ = ["CommandService", "MissionService", "Parameter", "ParameterService", "protocol_version",
           "timesync_reply", "vehicle_parameters"]
