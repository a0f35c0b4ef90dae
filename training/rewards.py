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
* ``task``: for the sustained missions (``approach-hold``, ``track-hold``) flown over
  the scenario families. The paper's LOS (Eq. 9 / 15) and zone (Eq. 17) scores stay; the
  close score becomes *potential-based* (Ng et al. 1999: a difference of one function of
  the state, so its sum over a flight telescopes and cannot be farmed), and terms the
  families need are added (weights in the mission file's ``[task_rewards]``):

  - approach: ``close_weight_per_km x (A_{t-1} - A_t)``, A the distance to an *aim
    point* ``aim_distance_m`` behind the target (law of cosines from D and AA, Eq. (T1)):
    from beside or ahead of the target the way to it leads around the target, and a
    close score on D alone would pay for flying at the target's nose;
    ``alignment_weight x exp(-0.5 (HCA / alignment_sigma)^2)`` inside
    ``alignment_distance_m``: arriving with the target's heading (the hold variant's
    HCA < 20 deg).
  - track: ``range_weight_per_km x (|D_{t-1} - D*| - |D_t - D*|)``, D* =
    ``desired_range_m``: closing pays only down to D*, so closing on until the 500 m
    near miss never does; ``altitude_weight x exp(-0.5 (d^z / altitude_sigma_m)^2)``: the
    paper's Mission 2 has no altitude term, and the chained UAV ended 1.2 km below the
    target (SPEC section 4).

  The failure penalty is *bounded by what flying on could still earn* (Eq. (T2)): a
  failure with k = timeout - t agent steps left costs ``P + r_min (1 - gamma^k) / (1 -
  gamma)``, where ``P`` is the file's episode reward (-10) and ``r_min`` bounds one step's
  score from below (only the potential terms can be negative: ``-w x 300 m/s x dt``).
  Flying on for the k steps at the worst, then timing out, returns at least ``r_min (1 -
  gamma^k) / (1 - gamma) + gamma^k P`` >= the failure's, in the discounted objective the
  learner maximises: crashing, overtaking or a near miss never pay more than flying on,
  even while the target pulls away and every step's reward is negative. The paper's -10
  is the cost of 200 m of closing at 50/km, so a dive into the ground was a cheap exit.
  Success pays ``5 + r_max / (1 - gamma)`` as in ``finish``.
* ``success``: a reward whose optimum *is* the mission's success condition (for the sustained
  missions; weights in the mission file's ``[success_rewards]``, defaults ``SUCCESS_DEFAULTS``):

  - **the hold's progress** as a potential: ``Psi(h) = hold_weight x min(h, H) / H``, h the steps the
    success condition has held without a break and H the mission's hold (151 steps for track-hold),
    paid as ``gamma Psi(h') - Psi(h)`` (Ng et al. 1999): a flat band -- the condition holds or not,
    nothing more for being deeper inside it (the ``task`` reward's D* = 1.2 km pulled a learner
    towards the near miss) -- whose gains a break takes back, so entering the band and leaving it
    again earns exactly nothing in the discounted objective (a per-step band reward was farmed: a
    learner in and out of the band scored more by timing out than by succeeding);
  - **shaping towards the band**: ``Phi(s') - Phi(s)`` with ``Phi = -sum_i w_i max(0, x_i -
    inner_share b_i)`` over each bounded quantity x_i and its bound b_i (``inner_share`` < 1 aims
    inside the band, not at its edge), plus, for tracking, the distance inside ``separation_min +
    near_margin`` (Eq. (S1)); for the approach the distance is to the aim point ``aim_distance_m``
    behind the target (Eq. (T1)), as in ``task``. Its sum over a flight telescopes to ``Phi(end) -
    Phi(start)``: it cannot be farmed. In the discounted objective it differs from Ng's form by a
    cost ``(1 - gamma) |Phi(s')|`` a step, >= 0 and zero in the inner band: it can only favour
    reaching the band sooner (Ng's form would pay ``(1 - gamma) |Phi|`` a step for staying *away*,
    which a flight's score then sums: a hands-off flight out-scored the law);
  - **the end**: success ``episode_rewards.success + success_bonus`` and the hold's potential kept;
    a crash, near miss or overtake ``-failure_penalty`` and a timeout 0, each also giving back the
    hold's potential (``Psi`` = 0 at an end that is not a success). A flight's score is then
    ``Phi(end) - Phi(start)`` plus ``hold_weight + bonus`` on success, ``-penalty`` on failure,
    nothing on a timeout (less a small cost for the time held, the ``(1 - gamma)`` of Ng's form).
"""
from __future__ import annotations

import math

from modpilot.companion.geometry import Geometry, wrap_pi
from modpilot.companion.missions import SUCCESS, TIMEOUT, Mission

REWARD_VARIANTS = ("paper", "finish", "task", "success")
CLOSING_SPEED_BOUND_MPS = 300.0  # bounds |D_{t-1} - D_t| / dt for r_max


def _gauss(x: float, sigma: float) -> float:
    return math.exp(-0.5 * (x / sigma) ** 2)


# Defaults of the task variant's parameters ([task_rewards] in a mission file overrides them).
TASK_DEFAULTS = {
    "approach": {"close_weight_per_km": 50.0, "aim_distance_m": 5000.0, "alignment_weight": 0.5,
                 "alignment_sigma_rad": math.radians(30.0), "alignment_distance_m": 20_000.0},
    "track": {"range_weight_per_km": 10.0, "desired_range_m": 1200.0, "altitude_weight": 0.3,
              "altitude_sigma_m": 150.0},
}


# Defaults of the success variant's parameters ([success_rewards] in a mission file overrides them): a whole hold
# is worth 10 and a success 100 more; the shaping's weights put a few units of potential between a typical start
# and the band (tracking from 12 km: 10; an approach from 100 km: 10), so one step's shaping is a few hundredths.
SUCCESS_DEFAULTS = {
    "approach": {"hold_weight": 10.0, "success_bonus": 100.0, "failure_penalty": 100.0, "inner_share": 0.8,
                 "distance_weight_per_km": 0.1, "aim_distance_m": 5000.0, "heading_weight_per_rad": 1.0,
                 "hca_weight_per_rad": 1.0, "altitude_weight_per_km": 1.0, "pitch_weight_per_rad": 2.0},
    "track": {"hold_weight": 10.0, "success_bonus": 100.0, "failure_penalty": 100.0, "inner_share": 0.8,
              "distance_weight_per_km": 1.0, "near_margin_m": 500.0, "near_weight_per_km": 5.0,
              "heading_weight_per_rad": 2.0, "aspect_weight_per_rad": 1.0, "altitude_weight_per_km": 2.0},
}


def success_weights(mission: Mission) -> dict[str, float]:
    return {**SUCCESS_DEFAULTS[mission.kind], **mission.success_rewards}


def success_potential(mission: Mission, g: Geometry, own_theta_rad: float, own_psi_rad: float) -> float:
    """Eq. (S1): Phi(s) <= 0, the weighted excess of each bounded quantity over ``inner_share`` of its
    success bound (0 anywhere inside the inner band), and for tracking the distance inside the
    near-miss margin."""
    w, s = success_weights(mission), mission.success
    inner = w["inner_share"]
    heading_error = abs(wrap_pi(g.heading_to_target_rad - own_psi_rad))
    excess = w["heading_weight_per_rad"] * max(0.0, heading_error - inner * s["heading_error_max_rad"])
    if mission.kind == "approach":
        aim = aim_distance_m(g, w["aim_distance_m"])
        excess += w["distance_weight_per_km"] * max(0.0, aim - inner * (s["distance_m"] - w["aim_distance_m"])) / 1000.0
        excess += w["altitude_weight_per_km"] * max(0.0, abs(g.dz_m) - inner * s["altitude_diff_max_m"]) / 1000.0
        excess += w["pitch_weight_per_rad"] * max(0.0, abs(own_theta_rad) - inner * s["pitch_max_rad"])
        if "hca_max_rad" in s:
            excess += w["hca_weight_per_rad"] * max(0.0, g.heading_cross_angle_rad - inner * s["hca_max_rad"])
        return -excess
    excess += w["distance_weight_per_km"] * max(0.0, g.distance_m - inner * s["distance_m"]) / 1000.0
    excess += w["aspect_weight_per_rad"] * max(0.0, g.aspect_angle_rad - inner * s["aspect_angle_max_rad"])
    if "altitude_difference_max_m" in s:
        excess += (w["altitude_weight_per_km"]
                   * max(0.0, abs(g.dz_m) - inner * s["altitude_difference_max_m"]) / 1000.0)
    if mission.separation_min_m is not None:
        near_m = mission.separation_min_m + w["near_margin_m"]
        excess += w["near_weight_per_km"] * max(0.0, near_m - g.distance_m) / 1000.0
    return -excess


def hold_potential(mission: Mission, held_steps: int) -> float:
    """Psi(h): the hold's progress, ``hold_weight x min(h, H) / H``."""
    return success_weights(mission)["hold_weight"] * min(held_steps, mission.hold_steps) / mission.hold_steps


def _success_step(mission: Mission, g: Geometry, previous: Geometry, own_theta_rad: float, own_psi_rad: float,
                  previous_theta_rad: float, previous_psi_rad: float, held: tuple[int, int], gamma: float) -> float:
    """One step's success-variant score: the hold's progress (Ng's form) and the shaping to the band.
    ``held``: the steps the condition had held before this step and after it."""
    hold = gamma * hold_potential(mission, held[1]) - hold_potential(mission, held[0])
    shaping = (success_potential(mission, g, own_theta_rad, own_psi_rad)
               - success_potential(mission, previous, previous_theta_rad, previous_psi_rad))
    return hold + shaping


def task_weights(mission: Mission) -> dict[str, float]:
    return {**TASK_DEFAULTS[mission.kind], **mission.task_rewards}


def aim_distance_m(g: Geometry, behind_m: float) -> float:
    """Eq. (T1): distance from the UAV to the point ``behind_m`` behind the target.

    The UAV is D from the target at angle AA from its tail, the aim point ``behind_m``
    along the tail: the law of cosines gives the third side.
    """
    d = g.distance_m
    return math.sqrt(max(0.0, d * d + behind_m * behind_m - 2.0 * d * behind_m * math.cos(g.aspect_angle_rad)))


def _task_step(mission: Mission, g: Geometry, previous: Geometry, own_theta_rad: float,
               own_psi_rad: float) -> float:
    t = task_weights(mission)
    paper = step_reward(mission, g, g.distance_m, own_theta_rad, own_psi_rad)  # LOS (+ zone), no close score
    if mission.kind == "approach":
        behind = t["aim_distance_m"]
        close = t["close_weight_per_km"] * (aim_distance_m(previous, behind) - aim_distance_m(g, behind)) / 1000.0
        align = 0.0
        if g.distance_m < t["alignment_distance_m"]:
            align = t["alignment_weight"] * _gauss(g.heading_cross_angle_rad, t["alignment_sigma_rad"])
        return paper + close + align
    star = t["desired_range_m"]
    close = t["range_weight_per_km"] * (abs(previous.distance_m - star) - abs(g.distance_m - star)) / 1000.0
    altitude = t["altitude_weight"] * _gauss(g.dz_m, t["altitude_sigma_m"])
    return paper + close + altitude


def task_step_bounds(mission: Mission) -> tuple[float, float]:
    """(r_min, r_max) of one step's task score: the potential term moves at most 300 m/s x dt."""
    t = task_weights(mission)
    moved_km = CLOSING_SPEED_BOUND_MPS * mission.agent_step_s / 1000.0
    w = mission.step_rewards
    if mission.kind == "approach":
        potential = t["close_weight_per_km"] * moved_km
        positive = w["los_altitude_weight"] + w["los_heading_weight"] + t["alignment_weight"]
    else:
        potential = t["range_weight_per_km"] * moved_km
        positive = (w["los_pitch_weight"] + w["los_heading_weight"] + t["altitude_weight"]
                    + w["zone_aa_offset_rad"] / w["zone_aa_scale_rad"])
    return -potential, positive + potential


def failure_penalty(mission: Mission, reason: str, steps_left: int, gamma: float) -> float:
    """Eq. (T2): the task variant's penalty for failing with ``steps_left`` agent steps to go."""
    r_min, _ = task_step_bounds(mission)
    k = max(0, steps_left)
    return mission.episode_rewards[reason] + r_min * (1.0 - gamma ** k) / (1.0 - gamma)


def score_step(mission: Mission, variant: str, g: Geometry, previous: Geometry, own_theta_rad: float,
               own_psi_rad: float, weights: dict[str, float] | None = None, *,
               previous_attitude: tuple[float, float] = (0.0, 0.0), held: tuple[int, int] = (0, 0),
               gamma: float = 0.99) -> float:
    """One step's score under reward ``variant`` (the env's one entry point). The success variant also reads
    ``previous_attitude`` (the own pitch and heading at ``previous``) and ``held`` (the steps the success
    condition had held before the step and after it)."""
    if variant == "success":
        return _success_step(mission, g, previous, own_theta_rad, own_psi_rad, *previous_attitude, held, gamma)
    if variant == "task":
        return _task_step(mission, g, previous, own_theta_rad, own_psi_rad)
    return step_reward(mission, g, previous.distance_m, own_theta_rad, own_psi_rad, weights)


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
    if variant == "task":
        return task_step_bounds(mission)[1]
    w = mission.step_weights(variant)
    close = w["close_weight_per_km"] * CLOSING_SPEED_BOUND_MPS * mission.agent_step_s / 1000.0
    if mission.kind == "approach":
        return w["los_altitude_weight"] + w["los_heading_weight"] + close
    zone = w["zone_aa_offset_rad"] / w["zone_aa_scale_rad"]
    return w["los_pitch_weight"] + w["los_heading_weight"] + close + zone


def episode_reward(mission: Mission, reason: str, variant: str = "paper", gamma: float = 0.99,
                   steps_left: int = 0, held_steps: int = 0) -> float:
    """The one-off reward when an episode ends for ``reason`` (Eq. 5-8, 11-14).

    ``steps_left``: agent steps to the mission's timeout (the task variant's Eq. T2); ``held_steps``: the
    steps the success condition held at the end (the success variant gives their potential back when the
    end is not a success).
    """
    if variant not in REWARD_VARIANTS:
        raise ValueError(f"reward variant {variant!r}: expected one of {REWARD_VARIANTS}")
    base = mission.episode_rewards[reason]
    if variant == "success":
        w = success_weights(mission)
        if reason == SUCCESS:
            return base + w["success_bonus"]
        given_back = -gamma * hold_potential(mission, held_steps)  # Psi = 0 at an end that is no success
        return given_back + (0.0 if reason == TIMEOUT else -w["failure_penalty"])
    if variant in ("finish", "task") and reason == SUCCESS:
        return base + max_step_reward(mission, variant) / (1.0 - gamma)
    if variant == "task" and reason != TIMEOUT:
        return failure_penalty(mission, reason, steps_left, gamma)
    return base
