"""The one mission sequence: handover, reference move, end -- and the env and the companion flying it alike."""
import math
from pathlib import Path

import numpy as np
import pytest

from modpilot.companion.geometry import Geometry
from modpilot.companion.missions import CRASH, SUCCESS, load_mission
from modpilot.companion.policy import load_pilot
from modpilot.companion.sequence import MissionSequence
from modpilot.training.env import MissionEnv
from modpilot.training.evaluate import evaluate, fly_episode

ROOT = Path(__file__).resolve().parents[2]
BASELINE = ROOT / "modules" / "baseline"
ALT_M = 6000.0


def picture(distance_m: float, aa_deg: float = 0.0) -> Geometry:
    """The target straight ahead at ``distance_m``, level, aspect angle ``aa_deg``."""
    return Geometry(distance_m, 0.0, 0.0, 0.0, 0.0, distance_m, math.radians(aa_deg), 0.0)


def test_a_handover_moves_the_reference_and_the_next_mission_is_judged_from_its_own_first_step():
    approach, track = load_mission("approach"), load_mission("track")
    seq = MissionSequence([approach, track], ["a", "t"])
    seq.begin(40.0, -3.0)
    far = seq.judge(picture(50_000.0), ALT_M, 0.0, 0.0, 40.0, -3.0)
    assert far.reason is None and not far.handover and seq.phase_steps == 1
    near = seq.judge(picture(5_000.0), ALT_M, 0.0, 0.0, 40.01, -3.0)  # approach success: D < 10 km
    assert near.handover and near.reason is None and seq.phase == 1 and seq.phase_steps == 0
    assert near.events == [{"event": "handover", "from": "a", "to": "t", "D_m": 5_000.0, "AA_deg": 0.0, "steps": 2}]
    north_m, east_m = near.moved_m
    assert north_m == pytest.approx(1112.0, rel=0.01) and abs(east_m) < 1e-6  # 0.01 deg of latitude
    assert seq.reference == (40.01, -3.0)
    # tracking succeeds only at D < 2.4 km: 5 km is flying on, judged as its step 1
    assert seq.judge(picture(5_000.0), ALT_M, 0.0, 0.0, 40.01, -3.0).reason is None and seq.phase_steps == 1
    end = seq.judge(picture(2_000.0), ALT_M, 0.0, 0.0, 40.01, -3.0)
    assert end.reason == SUCCESS and seq.done and end.events[0]["module"] == "t"
    with pytest.raises(RuntimeError, match="has ended"):
        seq.judge(picture(2_000.0), ALT_M, 0.0, 0.0, 40.01, -3.0)


def test_one_network_keeps_the_flights_reference_and_a_failure_ends_the_sequence():
    seq = MissionSequence([load_mission("approach"), load_mission("track")], move_reference=False)
    seq.begin(40.0, -3.0)
    assert seq.judge(picture(5_000.0), ALT_M, 0.0, 0.0, 40.2, -3.0).moved_m is None
    assert seq.reference == (40.0, -3.0)
    crash = seq.judge(picture(5_000.0), 50.0, 0.0, 0.0, 40.2, -3.0)  # below the crash altitude
    assert crash.reason == CRASH and crash.events[0]["event"] == "failure"
    with pytest.raises(ValueError, match="at least one mission"):
        MissionSequence([])


def _fly_with_the_envs_observation(env: MissionEnv, pilots, seed: int) -> dict:
    """The chain flown the way training flies it: the env's own observation, reference per mission."""
    obs, _ = env.reset(seed=seed)
    pilots[0].reset(trim_throttle=env.world.trim.throttle_norm)
    while True:
        action = pilots[env.phase].act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if info.get("handover"):
            pilots[env.phase].reset(trim_throttle=env.world.trim.throttle_norm,
                                    held_throttle=float(np.clip(action[2], 0.0, 1.0)))
        if terminated or truncated:
            return info


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_a_chain_is_evaluated_by_the_companions_pilot_and_flies_as_the_env_trains():
    approach = load_pilot(BASELINE / "pursuit-approach", mission="approach")
    track = load_pilot(BASELINE / "pursuit-track", mission="track")
    missions = ["approach", "track"]
    env = MissionEnv("uav_type1", missions, reward="finish", reference="mission")
    row = fly_episode(env, [approach, track], seed=3)  # the ModularPilot
    info = _fly_with_the_envs_observation(MissionEnv("uav_type1", missions, reward="finish",
                                                     reference="mission"), [approach, track], seed=3)
    assert row["reason"] == info["reason"] == SUCCESS and row["handover"] and row["pilot_handovers"] == 1
    assert row["steps"] == info["steps"] and row["score"] == pytest.approx(info["score"], abs=1e-9)
    report = evaluate([BASELINE / "pursuit-approach", BASELINE / "pursuit-track"], episodes=1, seed=3,
                      noise_scale=0.0)
    assert report.rows[0]["pilot_handovers"] == 1 and report.handover_rate == 1.0
