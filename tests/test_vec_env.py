"""GroupedSubprocVecEnv: the same trajectories as SB3's DummyVecEnv, however the envs are grouped."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from lerobot_roman.rl.vec_env import GroupedSubprocVecEnv


def _fns(n: int):
    return [lambda: gym.make("CartPole-v1") for _ in range(n)]  # (short episodes: auto-resets within a few steps)


def _trajectory(venv, steps: int = 80):
    venv.seed(11)
    out = [venv.reset()]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs, rew, done, infos = venv.step(rng.integers(0, 2, venv.num_envs))
        ends = [i.get("terminal_observation") for i in infos]
        out += [obs, rew, done, *[e for e in ends if e is not None]]
    return out


@pytest.mark.parametrize("n_workers,local", [(2, True), (3, False), (1, True)])
def test_grouped_envs_step_as_dummy_vec_env(n_workers, local):
    ref = DummyVecEnv(_fns(5))
    expected = _trajectory(ref)
    venv = GroupedSubprocVecEnv(_fns(5), n_workers, local=local)
    try:
        got = _trajectory(venv)
        assert len(got) == len(expected) and len(got) > 3 * 80  # (several episodes ended on the way)
        assert all(np.array_equal(a, b) for a, b in zip(got, expected, strict=True))
        venv.set_attr("tag", 7, indices=[1, 4])
        venv.set_attr("tag", 3, indices=[0])
        assert venv.get_attr("tag", indices=[4, 0, 1]) == [7, 3, 7]
        assert venv.env_method("get_wrapper_attr", "tag", indices=[1, 0]) == [7, 3]
        assert venv.env_is_wrapped(gym.Wrapper) == ref.env_is_wrapped(gym.Wrapper)
    finally:
        venv.close()
    assert venv.closed


def test_bad_worker_count_is_refused():
    with pytest.raises(ValueError, match="n_workers must be in 1..2"):
        GroupedSubprocVecEnv(_fns(2), 3)
