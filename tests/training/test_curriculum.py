import pytest

from modpilot.companion.missions import load_mission
from modpilot.training.curriculum import Algorithm2, CurriculumState


def run(algo, scores):
    zones, noises = [], []
    for score in scores:
        zone, noise = algo.next_episode()
        zones.append(zone)
        noises.append(noise)
        algo.episode_end(score, success=score > 0)
    return zones, noises


def test_zone_narrows_by_delta_times_n_and_noise_scales_with_n():
    algo = Algorithm2(load_mission("track").curriculum)  # T 4.6 km, delta 20 m, G 2.4 km, R_s 500
    zones, noises = run(algo, [600, 100, 600, 600])
    assert zones == pytest.approx([4600, 4600 - 20 * 1, 4600 - 20 - 20 * 1, 4600 - 40 - 20 * 2])
    assert noises == [0, 1, 1, 2]
    assert algo.state.successes == 3 and algo.state.episodes == 4


def test_zone_stops_at_the_goal_and_noise_freezes_there():
    algo = Algorithm2(load_mission("track").curriculum)
    zones, noises = run(algo, [600] * 40)
    assert min(zones) == 2400.0
    first_at_goal = zones.index(2400.0)
    assert all(z == 2400.0 for z in zones[first_at_goal:])
    # noise stops growing once T reached G, although N keeps counting
    assert len(set(noises[first_at_goal + 1:])) == 1
    assert algo.state.successes == 40
    assert noises[-1] == first_at_goal


def test_condition_counting_ignores_scores():
    algo = Algorithm2(load_mission("track").curriculum, counts="condition")
    algo.next_episode()
    algo.episode_end(10_000.0, success=False)
    algo.next_episode()
    algo.episode_end(-50.0, success=True)
    assert algo.state.successes == 1


def test_state_round_trips_through_a_file(tmp_path):
    algo = Algorithm2(load_mission("approach").curriculum)
    run(algo, [3000, 3000, 10])
    algo.save(tmp_path / "c.json")
    again = Algorithm2(load_mission("approach").curriculum, Algorithm2.load_state(tmp_path / "c.json"))
    assert again.state == algo.state
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="corrupt curriculum state"):
        Algorithm2.load_state(tmp_path / "bad.json")


def test_disabled_curriculum_flies_at_the_goal():
    algo = Algorithm2(load_mission("track").curriculum, enabled=False)
    assert algo.next_episode() == (2400.0, 0.0)
    assert CurriculumState().successes == 0
