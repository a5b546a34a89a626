"""PushT block keypoints and `set_env_to_state`, checked against gym-pusht's own observation and renderer."""

import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
import gymnasium as gym
import numpy as np
import pytest

from lerobot_tcfmp.data.pusht_keypoints import keypoints_from_block_pose, keypoints_from_state, set_env_to_state
from lerobot_tcfmp.data.pusht_source import PushTZarr


@pytest.fixture(scope="module")
def source():
    return PushTZarr()


def test_keypoints_equal_gym_pusht_observation_for_random_states():
    env = gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(0, 512, (100, 4)), rng.uniform(0, 2 * np.pi, 100)])
    expected = []
    for state in states:
        set_env_to_state(env, state)
        obs = env.unwrapped.get_obs()
        np.testing.assert_allclose(obs["agent_pos"], state[:2], atol=1e-9)
        expected.append(obs["environment_state"])
    np.testing.assert_allclose(keypoints_from_state(states), np.array(expected), atol=1e-4)
    np.testing.assert_allclose(keypoints_from_block_pose(states[:, 2:]), np.array(expected), atol=1e-9)
    env.close()


def test_keypoints_equal_observation_after_gym_pusht_reset():
    """Through gym-pusht's own reset path: whatever pose the env ends up in, we reproduce its obs."""
    env = gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos")
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        np.testing.assert_allclose(keypoints_from_block_pose(info["block_pose"]), obs["environment_state"], atol=1e-9)
    env.close()


def test_stored_states_set_into_gym_pusht_reproduce_images_and_keypoints(source):
    """The stored state is the pose gym-pusht draws: re-rendering it matches the stored frame."""
    env = gym.make("gym_pusht/PushT-v0", obs_type="pixels_agent_pos")
    env.reset(seed=0)
    for index in (0, 40, 170, 5000, 25649):
        state = source.state[index]
        set_env_to_state(env, state)
        rendered = env.unwrapped._render().astype(np.float64)  # (96, 96, 3) observation frame
        stored = source.read_images(index, index + 1)[0]
        assert np.abs(rendered - stored).mean() < 0.5
        observed = env.unwrapped.get_keypoints(env.unwrapped._block_shapes).reshape(16)
        np.testing.assert_allclose(keypoints_from_state(state), observed, atol=1e-4)
    env.close()
