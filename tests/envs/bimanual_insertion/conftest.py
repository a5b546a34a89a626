"""The shared state-observation insertion env of this folder's tests."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import pytest

from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv


@pytest.fixture(scope="module")
def state_env():
    env = BimanualInsertionEnv(obs_type="state")
    yield env
    env.close()
