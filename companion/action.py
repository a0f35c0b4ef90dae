"""The one action mapping: policy action (s_x, s_y, tau, rho) <-> stick commands <-> MANUAL_CONTROL.

The policy's action (paper Eq. 4, Table 3):

==========  ===========================  ===========  ===========================
 index      name                         range        +1 means
==========  ===========================  ===========  ===========================
 0          s_x  stick x (roll)          -1 .. 1      stick right: roll right
 1          s_y  stick y (pitch)         -1 .. 1      stick forward: nose down
 2          tau  throttle                 0 .. 1      full thrust
 3          rho  rudder pedal            -1 .. 1      right pedal: nose right
==========  ===========================  ===========  ===========================

The stick command uses JSBSim's normalised controls (the same signs); its MANUAL_CONTROL
encoding (x = pitch +1000 stick forward, y = roll +1000 right, z = thrust 0..1000,
r = yaw +1000 right) lives in ``mavlink_defs.manual_control``, which the SITL decodes with.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from modpilot.mavlink_defs.manual_control import (  # noqa: F401  (the wire half of the one mapping)
    StickCommand,
    clip,
    manual_control_to_stick,
    stick_to_manual_control,
)

ACTION_MAPPING_VERSION = 1
ACTION_LOW = np.array([-1.0, -1.0, 0.0, -1.0], dtype=np.float32)
ACTION_HIGH = np.array([1.0, 1.0, 1.0, 1.0], dtype=np.float32)
ACTION_NAMES = ("s_x", "s_y", "tau", "rho")
# the action's sign in the left-right mirror image (companion.features.LATERAL): roll and rudder reverse
ACTION_MIRROR = np.array([-1.0, 1.0, 1.0, -1.0], dtype=np.float32)


def action_to_stick(action: Sequence[float]) -> StickCommand:
    """(s_x, s_y, tau, rho) -> stick command, clipped to the ranges above."""
    s_x, s_y, tau, rho = action.tolist() if isinstance(action, np.ndarray) else (float(a) for a in action)
    # clipped as mavlink_defs.manual_control.clip does (NaN stays NaN), inline: it runs at every env step
    return StickCommand(-1.0 if s_x < -1.0 else 1.0 if s_x > 1.0 else s_x,
                        -1.0 if s_y < -1.0 else 1.0 if s_y > 1.0 else s_y,
                        -1.0 if rho < -1.0 else 1.0 if rho > 1.0 else rho,
                        0.0 if tau < 0.0 else 1.0 if tau > 1.0 else tau)


def stick_to_action(stick: StickCommand) -> np.ndarray:
    return np.array([stick.aileron_norm, stick.elevator_norm, stick.throttle_norm, stick.rudder_norm],
                    dtype=np.float32)
