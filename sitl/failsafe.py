"""The SITL's failsafe as pure functions: when it engages, and what it flies.

Real-time modes only (lockstep waits for the companion instead): no valid MANUAL_CONTROL
for ``FS_TIMEOUT`` seconds of sim time engages it; the next valid one releases it. While
engaged the vehicle flies wings level, pitch held at the trimmed attitude, trim throttle,
and says so in HEARTBEAT (system_status MAV_STATE_CRITICAL, custom_mode
MODPILOT_CUSTOM_MODE_FAILSAFE) and a STATUSTEXT.
"""
from __future__ import annotations

from modpilot.mavlink_defs.manual_control import clip

from .fdm import Controls, TrimResult
from .state import AircraftState

EPS_S = 1e-9  # sim times are sums of ticks: compare with a margin below one tick

# Gains of the hold (per radian and per radian/second), JSBSim's normalised controls.
ROLL_GAIN, ROLL_RATE_GAIN = 1.5, 0.5
PITCH_GAIN, PITCH_RATE_GAIN = 2.0, 1.0
YAW_RATE_GAIN = 0.5


def failsafe_due(sim_s: float, last_control_s: float, timeout_s: float) -> bool:
    """True once more than ``timeout_s`` of sim time has passed without valid MANUAL_CONTROL."""
    return sim_s - last_control_s > timeout_s + EPS_S


def failsafe_controls(own: AircraftState, trim: TrimResult) -> Controls:
    """Wings level, pitch at the trimmed attitude, trim throttle.

    Signs (``sitl.fdm.Controls``): right wing down (phi > 0) -> aileron < 0 (stick left);
    nose above trim (theta > trim) -> elevator > 0 (stick forward, nose down);
    yawing right (r > 0) -> rudder < 0.
    """
    return Controls(aileron_norm=clip(-ROLL_GAIN * own.phi_rad - ROLL_RATE_GAIN * own.p_rps, -1.0, 1.0),
                    elevator_norm=clip(PITCH_GAIN * (own.theta_rad - trim.theta_rad) + PITCH_RATE_GAIN * own.q_rps,
                                       -1.0, 1.0),
                    rudder_norm=clip(-YAW_RATE_GAIN * own.r_rps, -1.0, 1.0), throttle_norm=trim.throttle_norm)
