"""Rewards: the paper's Eq. (9)-(10) (approach) and (15)-(17) (tracking), and episode rewards.

Units. D in the close scores is in **kilometres**: the close score then sums over an
episode to the distance closed in km (~62 for a whole approach, ~5.6 x 5 = 28 for
tracking), next to per-step LOS and zone scores of order 1 over thousands of steps; with
D in metres the close score alone (62,000) would swamp the paper's success scores
R_s = 2500 and 500 and make them meaningless. With 0.2 s agent steps a good approach
(~5,000 steps, LOS ~0.5-1.6 per step) scores a few thousand and a good tracking episode
(~500-900 steps) several hundred, so R_s sits where the paper put it.

Variants (``REWARD_VARIANTS``):

* ``paper``: exactly as written: success +5, crash/overtake/timeout -10.
* ``finish``: the success bonus is raised to ``5 + r_max / (1 - gamma)``, where
  ``r_max`` bounds one step's score: no amount of staying near the target (which the
  desired-zone and LOS scores pay for, up to ~2 per step) is worth more, in SAC's
  discounted objective, than finishing. The prototype showed the paper's Mission 2
  reward being gamed by loitering (SPEC section 3). A mission file may also override
  step-reward weights for the variant (``[variants.finish.step_rewards]``): both
  missions raise the close weight to 50 per km. With the paper's weights, closing at
  61 m/s (approach) earns 0.012 per step beside up to 1.67 of LOS score, and closing at
  30 m/s (tracking) 0.03 beside 0.6: our first training runs learned to point at the
  target while falling behind it (final D growing to 75-117 km on the approach and
  13-30 km in tracking) and out-scored any run that closed.
"""
from __future__ import annotations

import math

from companion.geometry import Geometry, wrap_pi
from companion.missions import SUCCESS, Mission

REWARD_VARIANTS = ("paper", "finish")
CLOSING_SPEED_BOUND_MPS = 300.0  # bounds |D_{t-1} - D_t| / dt for r_max


def _gauss(x: float, sigma: float) -> float:
    return math.exp(-0.5 * (x / sigma) ** 2)


def step_reward(mission: Mission, g: Geometry, previous_distance_m: float,
                own_theta_rad: float, own_psi_rad: float, weights: dict[str, float] | None = None) -> float:
    """The per-step score of ``mission`` after one agent step (``weights``: a variant's, default the paper's)."""
    w = mission.step_rewards if weights is None else weights
    heading_error = wrap_pi(g.heading_to_target_rad - own_psi_rad)
    closed_km = (previous_distance_m - g.distance_m) / 1000.0
    if mission.kind == "approach":
        # Eq. (9): LOS score
        los = (w["los_altitude_weight"] * _gauss(g.dz_m, w["los_altitude_sigma_m"])
               + w["los_heading_weight"] * _gauss(heading_error, w["los_heading_sigma_rad"]))
        # Eq. (10): close score, D_{t-1} - D_t in km
        return los + w["close_weight_per_km"] * closed_km
    pitch_error = wrap_pi(g.pitch_to_target_rad - own_theta_rad)
    # Eq. (15): LOS score
    los = (w["los_pitch_weight"] * _gauss(pitch_error, w["los_pitch_sigma_rad"])
           + w["los_heading_weight"] * _gauss(heading_error, w["los_heading_sigma_rad"]))
    # Eq. (16): close score, 5 x (D_{t-1} - D_t) in km
    close = w["close_weight_per_km"] * closed_km
    # Eq. (17): desired-zone score
    zone = 0.0
    if (abs(g.aspect_angle_rad) < w["zone_aspect_angle_max_rad"]
            and abs(g.heading_cross_angle_rad) < w["zone_hca_max_rad"]
            and g.distance_m < w["zone_distance_m"]):
        zone = (w["zone_aa_offset_rad"] - abs(g.aspect_angle_rad)) / w["zone_aa_scale_rad"]
    return los + close + zone


def max_step_reward(mission: Mission, variant: str = "paper") -> float:
    """An upper bound on one step's score under ``variant``'s weights."""
    w = mission.step_weights(variant)
    close = w["close_weight_per_km"] * CLOSING_SPEED_BOUND_MPS * mission.agent_step_s / 1000.0
    if mission.kind == "approach":
        return w["los_altitude_weight"] + w["los_heading_weight"] + close
    zone = w["zone_aa_offset_rad"] / w["zone_aa_scale_rad"]
    return w["los_pitch_weight"] + w["los_heading_weight"] + close + zone


def episode_reward(mission: Mission, reason: str, variant: str = "paper", gamma: float = 0.99) -> float:
    """The one-off reward when an episode ends for ``reason`` (Eq. 5-8, 11-14)."""
    if variant not in REWARD_VARIANTS:
        raise ValueError(f"reward variant {variant!r}: expected one of {REWARD_VARIANTS}")
    base = mission.episode_rewards[reason]
    if variant == "finish" and reason == SUCCESS:
        return base + max_step_reward(mission, variant) / (1.0 - gamma)
    return base
