"""The feature sets of learned modules: egocentric, named, and refused by an unknown name."""
import math

import numpy as np
import pytest

from modpilot.companion.features import EGO_V1, EgoFeatures, FeatureError, make_features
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


def test_the_features_do_not_depend_on_the_compass_direction():
    observations = _observations(seed=3, steps=40)
    plain, turned = EgoFeatures(), EgoFeatures()
    for obs in observations:
        a, b = plain(obs), turned(_rotated(obs, math.radians(137.0)))
        # float32 observations: equal to a few parts in a million of their scale
        assert np.allclose(a, b, atol=2e-3), [(EGO_V1[i][0], a[i], b[i]) for i in np.flatnonzero(~np.isclose(a, b, atol=2e-3))]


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
