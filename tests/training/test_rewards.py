import math

import pytest

from companion.geometry import Geometry
from companion.missions import CRASH, SUCCESS, TIMEOUT, load_mission
from training.rewards import episode_reward, max_step_reward, step_reward


def geom(D_m=5000.0, dz_m=0.0, AA_deg=0.0, HCA_deg=0.0, bearing_deg=0.0, elevation_deg=0.0):
    return Geometry(D_m, 0.0, dz_m, math.radians(elevation_deg), math.radians(bearing_deg), D_m,
                    math.radians(AA_deg), math.radians(HCA_deg))


def test_approach_eq9_and_eq10():
    m = load_mission("approach")
    # Perfect alignment: LOS = 0.666 + 1; closing 30 m in a step: close = 0.03 (D in km)
    assert step_reward(m, geom(D_m=20_000), 20_030, 0.0, 0.0) == pytest.approx(1.666 + 0.03)
    # d^z = 500 m (one sigma) and 30 deg off (one sigma): both terms at exp(-0.5)
    r = step_reward(m, geom(D_m=20_000, dz_m=500, bearing_deg=30), 20_000, 0.0, 0.0)
    assert r == pytest.approx(1.666 * math.exp(-0.5))
    # Opening the range is negative close score
    assert step_reward(m, geom(D_m=20_000), 19_950, 0.0, 0.0) == pytest.approx(1.666 - 0.05)


def test_track_eq15_eq16_eq17():
    m = load_mission("track")
    # In the desired zone (AA 10 < 30, HCA 20 < 40, D 4 km < 5): zone = (40 - 10) / 30 = 1
    r = step_reward(m, geom(D_m=4000, AA_deg=10, HCA_deg=20), 4000, 0.0, 0.0)
    assert r == pytest.approx(0.6 + 1.0)
    # Close score is 5 x km closed
    r = step_reward(m, geom(D_m=6000, AA_deg=10, HCA_deg=20), 6010, 0.0, 0.0)
    assert r == pytest.approx(0.6 + 5 * 0.01)
    # Out of the zone by HCA: no zone score; 3 deg pitch error: exp(-0.5) on the pitch term
    r = step_reward(m, geom(D_m=4000, AA_deg=10, HCA_deg=45, elevation_deg=3), 4000, 0.0, 0.0)
    assert r == pytest.approx(0.3 * math.exp(-0.5) + 0.3)


def test_episode_rewards_paper_and_finish():
    m = load_mission("track")
    assert episode_reward(m, SUCCESS, "paper") == 5.0
    assert episode_reward(m, CRASH, "paper") == episode_reward(m, CRASH, "finish") == -10.0
    assert episode_reward(m, TIMEOUT, "finish") == -10.0
    bonus = episode_reward(m, SUCCESS, "finish", gamma=0.99)
    # Finishing beats staying forever at the best per-step score, in discounted terms.
    assert bonus > max_step_reward(m) / (1 - 0.99)
    with pytest.raises(ValueError, match="expected one of"):
        episode_reward(m, SUCCESS, "generous")


def test_a_variant_can_override_step_weights_from_the_mission_file():
    m = load_mission("approach")
    paper = step_reward(m, geom(D_m=20_000), 20_030, 0.0, 0.0, m.step_weights("paper"))
    finish = step_reward(m, geom(D_m=20_000), 20_030, 0.0, 0.0, m.step_weights("finish"))
    assert paper == pytest.approx(1.666 + 0.03) and finish == pytest.approx(1.666 + 50 * 0.03)
    track = load_mission("track")
    assert track.step_weights("finish") == {**track.step_rewards, "close_weight_per_km": 50.0}
    assert track.step_weights("paper") == track.step_rewards
