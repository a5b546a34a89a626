"""The success check (seated) and the tracking reward with its success bonus."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import numpy as np

from lerobot_tcfmp.envs.bimanual_insertion import geometry as g
from lerobot_tcfmp.envs.bimanual_insertion import task as T

from .helpers import run_expert


def test_success_check_seated_and_unseated(state_env):
    assert T.is_seated(np.zeros((2, 3)))
    assert not T.is_seated(np.array([[0.0025, 0, 0], [0, 0, 0]]))
    assert not T.is_seated(np.array([[0, 0, 0], [0, 0, -0.001]]))
    state_env.reset(seed=3)
    pos, rot = g.seated_adapter_pose()
    state_env.set_adapter_pose(pos, rot)
    assert state_env.is_success()
    state_env.set_adapter_pose(pos + [0, 0, 0.005], rot)
    assert not state_env.is_success()
    state_env.set_adapter_pose(pos + [0.003, 0, 0], rot)
    assert not state_env.is_success()


def test_reward_bounds_and_success_bonus(state_env):
    assert T.tracking_reward(np.zeros((2, 3)), np.zeros((2, 3))) == 0.0
    big = T.tracking_reward(np.full((2, 3), 10.0), np.ones((2, 3)))
    assert -2.0 <= big < -1.5
    info, rewards = run_expert(state_env, seed=0)
    assert info["is_success"]
    assert all(-2.0 <= r <= 0.0 for r in rewards[:-1])
    assert 98.0 <= rewards[-1] <= 100.0
