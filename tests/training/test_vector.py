"""training.vector: N envs in W worker processes fly what N single envs fly on the same seeds; bad
numbers of envs and a dead worker each get one line (real JSBSim, real processes)."""
import functools
import os
import signal
import time

import numpy as np
import pytest

from modpilot.training.registration import mission_env
from modpilot.training.vector import MAX_ENVS_PER_CORE, RolloutWorkerDied, check_envs, make_vec_env

SEED = 40


def _factory(index: int, flight_mode: str = "stabilised"):  # module level: picklable for the workers
    return mission_env("track-hold", "uav_type1", flight_mode=flight_mode)


def _actions(steps: int, envs: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    a = rng.uniform(-1.0, 1.0, (steps, envs, 4)).astype(np.float32)
    a[..., 2] = rng.uniform(0.5, 1.0, (steps, envs))
    return a


def _fly_vec(envs: int, workers: int, actions: np.ndarray):
    vec = make_vec_env(_factory, envs, workers)
    try:
        vec.seed(SEED)
        observations, rewards = [vec.reset()], []
        for a in actions:
            obs, reward, _done, _infos = vec.step(a)
            observations.append(obs)
            rewards.append(reward)
        return np.stack(observations), np.stack(rewards)
    finally:
        vec.close()


@pytest.mark.slow
def test_four_envs_in_two_workers_fly_what_four_single_envs_fly_on_the_same_seeds():
    actions = _actions(60, 4)
    batched_obs, batched_rewards = _fly_vec(4, 2, actions)
    inline_obs, inline_rewards = _fly_vec(4, 1, actions)
    assert np.array_equal(batched_obs, inline_obs) and np.array_equal(batched_rewards, inline_rewards)
    for i in range(4):  # env i is a single env whose first reset is seeded SEED + i
        env = _factory(i)
        single = [env.reset(seed=SEED + i)[0]]
        single += [env.step(a)[0] for a in actions[:, i]]
        assert np.array_equal(np.stack(single), batched_obs[:, i]), i
    assert not np.array_equal(batched_obs[:, 0], batched_obs[:, 1])  # the seeds differ, so do the flights


def test_bad_numbers_of_envs_and_workers_are_refused_in_one_line():
    with pytest.raises(ValueError, match=r"envs=0: expected a whole number of envs >= 1"):
        check_envs(0)
    with pytest.raises(ValueError, match=rf"envs=17: more than {MAX_ENVS_PER_CORE} per core \(2 cores: at most 16\)"):
        check_envs(17, cores=2)
    with pytest.raises(ValueError, match=r"workers=3: expected 1 to envs \(2\) processes"):
        check_envs(2, workers=3)
    check_envs(16, workers=2, cores=2)


@pytest.mark.slow
def test_a_worker_that_dies_ends_the_step_with_one_line_naming_it():
    vec = make_vec_env(functools.partial(_factory, flight_mode="manual"), 4, 2)
    try:
        vec.seed(1)
        vec.reset()
        vec.step(_actions(1, 4)[0])
        victim = vec.processes[1]  # worker 1: envs 2-3 (worker 0, envs 0-1, is this process)
        os.kill(victim.pid, signal.SIGKILL)
        time.sleep(0.2)
        with pytest.raises(RolloutWorkerDied, match=rf"rollout worker 1 \(pid {victim.pid}, exit code -9, envs 2-3\) "
                           r"died while the learner waited on it"):
            vec.step(_actions(1, 4)[0])
    finally:
        vec.close()
