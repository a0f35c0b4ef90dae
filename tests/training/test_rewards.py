import math

import pytest

from modpilot.companion.geometry import Geometry
from modpilot.companion.missions import CRASH, SUCCESS, TIMEOUT, load_mission
from modpilot.training.rewards import episode_reward, max_step_reward, step_reward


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


# --------------------------------------------------------------------------- the task variant
from modpilot.companion.missions import FAILURES, NEAR_MISS, OVERTAKE  # noqa: E402
from modpilot.training.rewards import aim_distance_m, failure_penalty, score_step, task_step_bounds  # noqa: E402


@pytest.mark.parametrize("name", ["track-hold", "approach-hold"])
@pytest.mark.parametrize("gamma", [0.99, 0.995])
def test_failing_never_pays_more_than_flying_on_at_the_worst(name, gamma):
    """Eq. (T2): with k steps left, crashing now scores no more than k steps at r_min, then a timeout."""
    m = load_mission(name)
    r_min, r_max = task_step_bounds(m)
    assert r_min < 0 < r_max
    timeout = episode_reward(m, TIMEOUT, "task", gamma)
    for k in [1, 2, 10, 100, 1000, m.timeout_steps - 1, m.timeout_steps]:
        fly_on = sum(r_min * gamma ** i for i in range(k)) + gamma ** k * timeout
        for reason in (CRASH, OVERTAKE, NEAR_MISS):
            assert episode_reward(m, reason, "task", gamma, steps_left=k) <= fly_on + 1e-9
    # at the timeout itself a failure costs what the timeout costs: no cliff at the end
    assert failure_penalty(m, CRASH, 0, gamma) == timeout == -10.0
    # and an early crash costs far more than the paper's -10
    assert failure_penalty(m, CRASH, m.timeout_steps, gamma) < -50.0
    assert set(FAILURES) == {CRASH, OVERTAKE, NEAR_MISS, TIMEOUT}


@pytest.mark.parametrize("name", ["track-hold", "approach-hold"])
def test_task_steps_stay_within_their_bounds(name):
    m = load_mission(name)
    r_min, r_max = task_step_bounds(m)
    rng = __import__("numpy").random.default_rng(0)
    moved = 300.0 * m.agent_step_s
    for _ in range(2000):
        d = rng.uniform(600, 90_000)
        g0 = geom(D_m=d, dz_m=rng.uniform(-2000, 2000), AA_deg=rng.uniform(0, 180), HCA_deg=rng.uniform(0, 180),
                  bearing_deg=rng.uniform(-30, 30), elevation_deg=rng.uniform(-10, 10))
        g1 = g0._replace(distance_m=d + rng.uniform(-moved, moved))
        r = score_step(m, "task", g1, g0, 0.0, 0.0)
        assert r_min - 1e-9 <= r <= r_max + 1e-9


def test_task_close_terms_are_potentials_that_telescope():
    track = load_mission("track-hold")
    # from 8 km to 1.2 km (D*) and out to 3 km: the range term sums to 10/km x (6.8 - 1.8) = 50
    path = [8000 - 100 * i for i in range(69)] + [1200 + 100 * i for i in range(1, 19)]
    total = sum(score_step(track, "task", geom(D_m=b, AA_deg=90, HCA_deg=90, bearing_deg=90, dz_m=5000, elevation_deg=45),
                           geom(D_m=a, AA_deg=90, HCA_deg=90, bearing_deg=90, dz_m=5000, elevation_deg=45), 0.0, 0.0)
                for a, b in zip(path, path[1:]))
    assert total == pytest.approx(10.0 * (6.8 - 1.8), abs=0.05)  # LOS, zone, altitude ~0 off the line
    # the approach's aim point 5 km behind the target: directly behind at 5 km is distance 0
    assert aim_distance_m(geom(D_m=5000, AA_deg=0), 5000) == pytest.approx(0.0, abs=1e-6)
    assert aim_distance_m(geom(D_m=5000, AA_deg=180), 5000) == pytest.approx(10_000)
