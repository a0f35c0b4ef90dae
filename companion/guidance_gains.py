"""The guidance law's parameters: one typed set of gains per mode, units in the names.

``GuidanceGains()`` holds the tracking mode's values, ``APPROACH_GAINS`` the approach's; a
guidance module's ``guidance.toml`` writes every gain out (``modules/baseline/``), and a
user's copy may change any of them (checked: unknown names get a "did you mean").
``docs/guidance.md`` gives the reason for each value and how it was tuned.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields, replace

from .contract import ModuleError

MAX_LEAD_S = 5.0  # the predictor's leads: a link later than this is a lost one (sitl.link_spec's own limits are lower)


@dataclass(frozen=True)
class GuidanceGains:
    """The law's parameters (SI units, angles in degrees as named). Defaults: the track mode."""

    # -- estimation
    target_window_s: float = 6.0  # the target's track is fitted over this much of its past (TargetTrack)
    target_climb_fit_degree: float = 2.0  # 1: its climb rate from a straight-line fit (noisy reports), 2: quadratic
    # > 0: the target's motion from its distinct reports (estimation.ReportTrack: heading from HCA, speed
    # fitted along its path over this long, turn rate over target_rate_window_s); 0: the fit above
    target_speed_window_s: float = 0.0
    target_rate_window_s: float = 4.0  # ReportTrack's turn rate: a straight line through this much of headings
    altitude_filter_s: float = 0.0  # low-pass time constant of the altitude difference d^z (0: none)
    pitch_filter_s: float = 0.0  # low-pass time constant of the pitch command (0: none): gusts move alpha
    own_lead_s: float = 0.0  # predictor: the own-ship's telemetry is taken to be this old (0: none)
    target_lead_s: float = 0.0  # predictor: the target's reports are taken to be this old (0: none)
    # -- geometry of the aim point
    standoff_m: float = 2000.0  # aim point behind the target's tail
    pursuit_range_m: float = 2500.0  # inside this (horizontal) range the aim point is the target
    clear_range_m: float = 3000.0  # go-around circle around the target when beside / ahead
    direct_aspect_deg: float = 60.0  # |aspect| up to this: aim on the tail
    around_aspect_deg: float = 100.0  # |aspect| from this: aim on the go-around circle
    sweep_deg: float = 60.0  # the go-around aim point leads the UAV toward the tail by this
    # -- lateral guidance
    heading_gain_per_s: float = 0.25  # heading rate per heading error (1/s)
    los_rate_gain: float = 1.0  # N: feed-forward of the aim point's line-of-sight rate
    heading_rate_max_deg_s: float = 6.0
    bank_max_deg: float = 30.0
    bank_hard_max_deg: float = 45.0  # allowed when the target's own turn needs more than the above
    bank_turn_margin: float = 1.3  # bank limit >= this x the bank that matches the target's turn
    # -- speed schedule and braking
    desired_range_m: float = 1500.0  # mid-zone: 1 km clear of the near miss (500 m), 0.9 km inside D < 2.4 km
    stop_range_m: float = 1000.0  # braking curve: planned closure reaches zero here
    range_gain_per_s: float = 0.02  # closure (m/s) per m of range error
    closure_max_mps: float = 60.0
    opening_max_mps: float = 20.0
    brake_decel_mps2: float = 0.3  # what idle can bleed, with margin
    weave_max_deg: float = 60.0  # heading offset from the line of sight that flies off a surplus
    weave_margin_mps: float = 3.0  # closure above the braking curve tolerated before weaving
    weave_aspect_deg: float = 35.0  # reverse the weave when the UAV is this far off the tail
    weave_turn_rate_deg_s: float = 0.5  # a target turning faster: weave outside its turn only
    # the weave's offset is at least weave_closure_offset_deg while the ground closure flown exceeds the
    # braking curve by more than weave_closure_margin_mps (0: off): in a tailwind the offset's geometry,
    # which takes the ground speed for the airspeed (the observation has none), closes too fast
    weave_closure_margin_mps: float = 0.0
    weave_closure_offset_deg: float = 90.0
    trade_height_max_m: float = 200.0  # a surplus climbs up to this above the target (hold: |d^z| < 300 m)
    speed_min_mps: float = 68.0  # below the slowest target (76 m/s); the alpha guard keeps it flyable
    speed_max_mps: float = 185.0  # both reach 190 m/s at ~0.93 throttle
    cruise_speed_mps: float = 160.0  # while flying around the target
    # -- vertical
    altitude_gain_per_s: float = 0.1  # climb rate (m/s) per m of altitude error: a 10 s time constant
    path_angle_max_deg: float = 5.0
    path_p: float = 0.5  # pitch (rad) per path-angle error (rad)
    path_i_per_s: float = 0.15
    alpha_max_deg: float = 11.0  # pitch is limited so that alpha stays below this
    alpha_soft_deg: float = 9.0  # above this alpha the speed command rises: too slow for the turn
    alpha_speed_gain_mps_deg: float = 5.0
    # -- inner loops (stick per rad, per rad/s), at the reference dynamic pressure; soft enough to
    #    stay stable with 0.6 s of telemetry delay on both types (twice that gain oscillated)
    reference_speed_mps: float = 152.4  # 500 ft/s at 25,000 ft: where the gains were tuned
    reference_alt_m: float = 7620.0
    bank_p: float = 1.0
    roll_rate_d: float = 0.3
    bank_i_per_s: float = 0.1
    pitch_p: float = 1.0
    pitch_rate_d: float = 0.5
    pitch_i_per_s: float = 0.4
    sideslip_p: float = 1.0
    sideslip_washout_s: float = 5.0  # a steady "sideslip" from ground velocity is wind drift: ignore it
    yaw_rate_d: float = 0.5
    speed_p: float = 0.03  # throttle per m/s of speed error
    speed_i_per_s: float = 0.004
    throttle_climb_ff: float = 2.0  # throttle per rad of commanded path angle

    def updated(self, data: dict, where: str) -> GuidanceGains:
        """These gains with ``data``'s (a [gains] table) in their place, each checked."""
        known = {f.name for f in fields(self)}
        for key, value in data.items():
            if key not in known:
                close = difflib.get_close_matches(key, sorted(known), n=1)
                hint = f" Did you mean {close[0]!r}?" if close else ""
                raise ModuleError(f"{where}: unknown gain {key!r}.{hint}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ModuleError(f"{where}: gain {key} = {value!r}: expected a finite number")
        if data.get("target_climb_fit_degree", 2) not in (1, 2):
            raise ModuleError(f"{where}: gain target_climb_fit_degree = {data['target_climb_fit_degree']!r}: "
                              "expected 1 (a straight line) or 2 (a quadratic)")
        if data.get("target_speed_window_s", 0.0) < 0.0:
            raise ModuleError(f"{where}: gain target_speed_window_s = {data['target_speed_window_s']!r}: expected a "
                              "window >= 0 s (0: the quadratic fit of target_window_s)")
        for key in ("altitude_filter_s", "pitch_filter_s"):
            if data.get(key, 0.0) < 0.0:
                raise ModuleError(f"{where}: gain {key} = {data[key]!r}: expected a time constant >= 0 s (0: no filter)")
        if data.get("weave_closure_margin_mps", 0.0) < 0.0:
            raise ModuleError(f"{where}: gain weave_closure_margin_mps = {data['weave_closure_margin_mps']!r}: "
                              "expected a margin >= 0 m/s (0: off)")
        if not 0.0 <= data.get("weave_closure_offset_deg", 90.0) <= 180.0:
            raise ModuleError(f"{where}: gain weave_closure_offset_deg = {data['weave_closure_offset_deg']!r}: "
                              "expected 0 to 180 deg off the line of sight")
        if data.get("target_rate_window_s", 4.0) <= 0.0:
            raise ModuleError(f"{where}: gain target_rate_window_s = {data['target_rate_window_s']!r}: expected a "
                              "window > 0 s")
        for key in ("own_lead_s", "target_lead_s"):
            if not 0.0 <= data.get(key, 0.0) <= MAX_LEAD_S:
                raise ModuleError(f"{where}: gain {key} = {data[key]!r}: expected 0 to {MAX_LEAD_S:g} s (how old "
                                  "the predictor takes the telemetry to be)")
        return replace(self, **{k: float(v) for k, v in data.items()})


# The approach differs in geometry and speed: aim 5 km behind the target and hold 6 km (well
# inside the 8 km ring of Eq. 5); fly around a target seen from beside or ahead at 12 km (the
# overtake zone is 5 km, a 30 deg turn at 150 m/s is 4 km across); no climbs and no slow
# flight (Eq. 5 wants |theta| < 5 deg, and level theta = alpha); weave at most 15 deg
# (|h^t - psi| < 20 deg) -- the tracking module brakes the rest after the handover.
APPROACH_GAINS = GuidanceGains(standoff_m=5000.0, pursuit_range_m=8000.0, clear_range_m=12000.0,
                               desired_range_m=6000.0, stop_range_m=4500.0, closure_max_mps=80.0,
                               trade_height_max_m=0.0, alpha_soft_deg=3.5, weave_max_deg=15.0)
DEFAULT_GAINS = {"track": GuidanceGains(), "approach": APPROACH_GAINS}
