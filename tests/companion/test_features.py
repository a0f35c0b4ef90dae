"""The feature sets of learned modules: egocentric, named, and refused by an unknown name."""
import math

import numpy as np
import pytest

from modpilot.companion.action import ACTION_MIRROR
from modpilot.companion.features import EGO_V1, LATERAL, FeatureError, make_features
from modpilot.companion.observation import HISTORY, INDEX, SCALES, STATE_SIZE
from modpilot.training.env import MissionEnv


def _observations(seed: int, steps: int) -> list[np.ndarray]:
    env = MissionEnv("uav_type1", ["track-hold"], reward="task")
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.array([0.1, 0.0, 0.7, 0.0], dtype=np.float32))
        out.append(obs)
    env.close()
    return out


def _rotated(obs: np.ndarray, angle: float) -> np.ndarray:
    """The same flight seen with every compass direction turned by ``angle`` (north-aligned values only)."""
    frames = obs.astype(np.float64).reshape(HISTORY, STATE_SIZE) * SCALES
    c, s = math.cos(angle), math.sin(angle)
    for north, east in (("x", "y"), ("dx", "dy")):
        n, e = frames[:, INDEX[north]].copy(), frames[:, INDEX[east]].copy()
        frames[:, INDEX[north]], frames[:, INDEX[east]] = c * n - s * e, s * n + c * e
    frames[:, INDEX["psi"]] = (frames[:, INDEX["psi"]] + angle + math.pi) % (2 * math.pi) - math.pi
    return (frames / SCALES).reshape(-1).astype(np.float32)


@pytest.mark.parametrize("name", ["ego-v1", "ego-v2", "ego-v3"])
def test_the_features_do_not_depend_on_the_compass_direction(name):
    observations = _observations(seed=3, steps=40)
    plain, turned = make_features(name), make_features(name)
    table = plain.table
    for obs in observations:
        a, b = plain(obs), turned(_rotated(obs, math.radians(137.0)))
        assert a.shape == (len(table),) == (plain.size,)
        # float32 observations: equal to a few parts in a million of their scale
        assert np.allclose(a, b, atol=2e-3), [(table[i][0], a[i], b[i]) for i in np.flatnonzero(~np.isclose(a, b, atol=2e-3))]


def _mirrored(obs: np.ndarray) -> np.ndarray:
    """The same flight reflected east-west: every east value, heading, roll, sideways speed and rate reversed."""
    frames = obs.astype(np.float64).reshape(HISTORY, STATE_SIZE) * SCALES
    for name in ("y", "dy", "psi", "phi", "v", "p", "r", "ht_minus_psi", "AA", "HCA"):
        frames[:, INDEX[name]] *= -1.0
    return (frames / SCALES).reshape(-1).astype(np.float32)


@pytest.mark.parametrize("name", ["ego-v1", "ego-v2", "ego-v3"])
def test_the_mirror_signs_are_the_features_of_the_mirrored_flight(name):
    """Reflect a turning flight and its actions: each feature keeps its value or changes sign as ``mirror`` says
    (a wrong entry of LATERAL would teach --dagger-mirror's network the wrong image)."""
    observations = _observations(seed=5, steps=40)
    plain, mirrored = make_features(name), make_features(name)
    table, signs = plain.table, plain.mirror
    assert {n for (n, _, _), sign in zip(table, signs) if sign < 0} == LATERAL & {n for n, _, _ in table}
    moved = np.zeros(plain.size, bool)
    for k, obs in enumerate(observations):
        a, b = plain(obs), mirrored(_mirrored(obs))
        wrong = np.flatnonzero(~np.isclose(a * signs, b, atol=2e-3))
        assert not len(wrong), [(table[i][0], a[i], b[i]) for i in wrong]
        moved |= np.abs(a) > 1e-2
        action = np.array([0.1, -0.05 * (k % 3), 0.7, 0.02 * k], dtype=np.float32)
        plain.record(action)
        mirrored.record(action * ACTION_MIRROR)
    lateral = signs < 0
    assert moved[lateral].sum() >= 0.8 * lateral.sum()  # the flight turns: the test sees most lateral features


def test_the_target_frame_places_the_uav_behind_or_beside_it_and_counts_the_aspect_round():
    features = make_features("ego-v3")
    names = [name for name, _, _ in features.table]

    def seen(dx_m: float, dy_m: float) -> dict:  # the target (flying north) at (dx, dy) from a UAV flying north
        frames = []
        for k in range(HISTORY):
            ago = (HISTORY - 1 - k) * 0.2
            raw = np.zeros(STATE_SIZE)
            raw[INDEX["x"]], raw[INDEX["z"]], raw[INDEX["u"]] = -150.0 * ago, 7620.0, 150.0
            raw[INDEX["dx"]], raw[INDEX["dy"]] = dx_m + 50.0 * ago, dy_m  # the target at 100 m/s
            raw[INDEX["D"]] = math.hypot(raw[INDEX["dx"]], dy_m)
            frames.append(raw / SCALES)
        x = features(np.concatenate(frames).astype(np.float32)) * features.scales
        return dict(zip(names, x))

    features.reset()
    tail = seen(3000.0, 0.0)  # 3 km straight behind it, closing at 50 m/s
    assert tail["behind"] == pytest.approx(3000.0, abs=5.0) and abs(tail["beside"]) < 5.0
    assert tail["rel_v_behind"] == pytest.approx(-50.0, abs=1.0) and tail["course_vs_target_cos"] == pytest.approx(1.0)
    features.reset()
    right = seen(0.0, -2000.0)  # beside it, 2 km to its right
    assert right["beside"] == pytest.approx(2000.0, abs=5.0) and abs(right["behind"]) < 60.0
    # the aspect counted round (+ = clockwise from its tail): ahead of it, from just right of its nose
    # (-174.3 deg) to just left of it is 11.4 deg farther on (-185.7), not a jump to +174.3
    features.reset()
    assert math.degrees(seen(-5000.0, -500.0)["aspect_unwrapped"]) == pytest.approx(-174.3, abs=0.5)
    across = seen(-5000.0, 500.0)
    assert math.degrees(across["aspect_unwrapped"]) == pytest.approx(-185.7, abs=0.5)
    assert across["aspect_sin"] == pytest.approx(math.sin(math.radians(174.3)), abs=0.01)  # the wrapped one jumps


def test_the_table_names_every_value_and_the_last_actions_are_remembered():
    features = make_features("ego-v1")
    features.reset(trim_throttle=0.63)
    obs = _observations(seed=4, steps=1)
    x = features(obs[0])
    assert x.shape == (len(EGO_V1),) == (features.size,)
    names = [name for name, _, _ in EGO_V1]
    assert x[names.index("trim_throttle")] == pytest.approx(0.63)
    assert x[names.index("tau_1")] == pytest.approx(0.63)  # neutral memory: trim throttle
    features.record(np.array([0.5, -0.25, 0.9, 0.1]))
    x = features(obs[1])
    assert [x[names.index(n)] for n in ("s_x_1", "s_y_1", "tau_1", "rho_1")] == pytest.approx([0.5, -0.25, 0.9, 0.1])
    assert x[names.index("s_x_2")] == 0.0


def test_an_unknown_feature_set_names_the_choices():
    with pytest.raises(FeatureError, match=r"'ego-v9'.*Did you mean 'ego-v"):
        make_features("ego-v9")
