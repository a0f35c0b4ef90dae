"""The success reward (training.rewards, variant "success"): its optimum is the mission's success condition.

Flown with real JSBSim over the tracking family: the stabilised law scores near the top, a hands-off pilot near
the bottom, and the law pushed into failures (full throttle: it overtakes or passes too close) below every success.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from modpilot.companion.geometry import Geometry
from modpilot.companion.missions import MissionError, load_mission
from modpilot.training.env import MissionEnv
from modpilot.training.evaluate import fly_episode, load_pilots
from modpilot.training.rewards import episode_reward, score_step, success_potential, success_weights

SEEDS = range(50_000, 50_003)


def _geometry(distance_m=1500.0, aspect_rad=0.0, dz_m=0.0, bearing_rad=0.0, hca_rad=0.0) -> Geometry:
    return Geometry(distance_m=distance_m, dx_m=distance_m, dy_m=0.0, dz_m=dz_m, heading_to_target_rad=bearing_rad,
                    pitch_to_target_rad=0.0, aspect_angle_rad=aspect_rad, heading_cross_angle_rad=hca_rad)


def test_the_potential_is_flat_inside_the_band_and_falls_with_each_excess():
    m = load_mission("track-hold")
    assert success_potential(m, _geometry(1500.0), 0.0, 0.0) == 0.0  # inside: 1.0-1.92 km, on the tail, level
    far, farther = (success_potential(m, _geometry(d), 0.0, 0.0) for d in (5000.0, 9000.0))
    assert farther < far < 0.0
    assert success_potential(m, _geometry(600.0), 0.0, 0.0) < success_potential(m, _geometry(900.0), 0.0, 0.0) < 0.0
    assert success_potential(m, _geometry(dz_m=400.0), 0.0, 0.0) < 0.0
    assert success_potential(m, _geometry(aspect_rad=math.radians(70.0)), 0.0, 0.0) < 0.0
    assert success_potential(m, _geometry(bearing_rad=0.3), 0.0, 0.0) < 0.0  # nose 17 deg off the target


def test_a_step_pays_the_holds_progress_and_the_potentials_difference():
    m = load_mission("track-hold")
    inside, outside = _geometry(1500.0), _geometry(3000.0)
    w, hold = success_weights(m)["hold_weight"], m.hold_steps
    assert score_step(m, "success", inside, inside, 0.0, 0.0, held=(0, 1), gamma=0.99) == pytest.approx(
        0.99 * w / hold)
    # in the band, deeper inside or not, the same: no preferred point
    assert score_step(m, "success", _geometry(1100.0), inside, 0.0, 0.0, held=(5, 6)) == score_step(
        m, "success", inside, inside, 0.0, 0.0, held=(5, 6))
    # a break gives the hold's progress back
    assert score_step(m, "success", outside, inside, 0.0, 0.0, held=(100, 0)) < -w * 100 / hold + 1.0
    closing = score_step(m, "success", _geometry(2900.0), outside, 0.0, 0.0)
    assert closing == pytest.approx(0.1, abs=1e-9)  # 100 m closed at 1 per km, not yet in the band
    assert score_step(m, "success", outside, _geometry(2900.0), 0.0, 0.0) == pytest.approx(-0.1, abs=1e-9)


def test_in_and_out_of_the_band_earns_nothing_in_the_discounted_objective():
    m, gamma = load_mission("track-hold"), 0.99
    inside = _geometry(1500.0)
    held, ret, discount = 0, 0.0, 1.0
    for t in range(3000):  # 140 steps in the band, one out, again and again: never the 151 of a success
        after = 0 if t % 141 == 140 else held + 1
        ret += discount * score_step(m, "success", inside, inside, 0.0, 0.0, held=(held, after), gamma=gamma)
        held, discount = after, discount * gamma
    ret += discount * episode_reward(m, "timeout", "success", gamma=gamma, held_steps=held)
    assert abs(ret) < 1e-9


def test_the_terminal_rewards_make_success_the_optimum():
    m = load_mission("track-hold")
    w = success_weights(m)
    success = episode_reward(m, "success", "success", gamma=0.99, held_steps=m.hold_steps)
    assert success == pytest.approx(m.episode_rewards["success"] + w["success_bonus"])
    for reason in ("crash", "near_miss", "overtake"):
        assert episode_reward(m, reason, "success", gamma=0.99) == -w["failure_penalty"]
        assert episode_reward(m, reason, "success", gamma=0.99, held_steps=50) < -w["failure_penalty"]
    assert episode_reward(m, "timeout", "success", gamma=0.99) == 0.0  # a truncation, bootstrapped


def test_a_mission_file_refuses_negative_weights_and_a_share_outside_0_1(tmp_path):
    source = load_mission("track-hold").source
    text = open(source).read()
    for bad, match in (("hold_weight = -1.0", "hold_weight < 0"), ("inner_share = 1.5", "inner_share")):
        path = tmp_path / "m.toml"
        path.write_text(text + f"\n[success_rewards]\n{bad}\n")
        with pytest.raises(MissionError, match=match):
            load_mission(path)
    path = tmp_path / "m.toml"
    path.write_text(text + "\n[success_rewards]\nhold_weight = 2.0\n")
    assert success_weights(load_mission(path))["hold_weight"] == 2.0
    assert replace(load_mission(path), success_rewards={}).success_rewards == {}


class HandsOff:
    name = "hands-off"

    def reset(self, trim_throttle=None, held_throttle=None):
        self.throttle = 0.7 if trim_throttle is None else trim_throttle

    def act(self, observation):
        return np.array([0.0, 0.0, self.throttle, 0.0], np.float32)


class FullThrottle:
    """The law with the throttle held at full: it runs into the target (overtake or near miss)."""

    name = "full-throttle law"

    def __init__(self, law):
        self.law = law

    def reset(self, trim_throttle=None, held_throttle=None):
        self.law.reset(trim_throttle=trim_throttle)

    def act(self, observation):
        action = np.array(self.law.act(observation), np.float32)
        action[2] = 1.0
        return action


@pytest.fixture(scope="module")
def scores():
    law = load_pilots(["baseline/pursuit-track-stabilised"], aircraft="uav_type1")[0]
    out = {}
    for name, pilot in (("law", law), ("hands-off", HandsOff()), ("full throttle", FullThrottle(law))):
        rows = []
        for seed in SEEDS:
            env = MissionEnv("uav_type1", ["track-hold"], reward="success", scenario="track-any",
                             flight_mode="stabilised")
            rows.append(fly_episode(env, [pilot], seed))
            env.close()
        out[name] = rows
    return out


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_the_law_scores_at_the_top_and_hands_off_and_failures_below_every_success(scores):
    law, hands, rush = scores["law"], scores["hands-off"], scores["full throttle"]
    assert all(r["reason"] == "success" for r in law)
    assert all(r["reason"] == "timeout" for r in hands)
    assert all(r["reason"] in ("overtake", "near_miss") for r in rush)
    lowest_success = min(r["score"] for r in law)
    assert lowest_success > 100.0  # the terminal bonus (105) and the hold's potential
    assert max(r["score"] for r in hands + rush) < 0.0 < lowest_success
    # a failure scores below flying on to the timeout hands-off, on average
    assert np.mean([r["score"] for r in rush]) < np.mean([r["score"] for r in hands])
