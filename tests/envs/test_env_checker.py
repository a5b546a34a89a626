"""gymnasium's own API checker (`gymnasium.utils.env_checker.check_env`) on both envs of this package:
spaces, seeded reset and step determinism, returned data not reused, and (once per env type) rendering
and closing twice.

Kept cheap: small images, and the render check (two more envs, each rendering) only where noted.
"""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym ids)
import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

from lerobot_tcfmp.envs import BIMANUAL_INSERTION_ID, PUSHT_GOAL_ID
from lerobot_tcfmp.envs.bimanual_insertion.constants import NOISE_CHOICES, OBS_TYPES
from lerobot_tcfmp.envs.pusht_goal.goals import GOAL_NAMES

# Every observation type gym-pusht's PushTEnv accepts (the LeRobot config offers the two with an agent position).
PUSHT_OBS_TYPES = ("state", "pixels", "environment_state_agent_pos", "pixels_agent_pos")


@pytest.mark.parametrize("noise", NOISE_CHOICES)
@pytest.mark.parametrize("obs_type", OBS_TYPES)
def test_insertion_env_passes_gymnasium_check_env(obs_type, noise):
    # The unwrapped env (check_env warns about wrappers); gym.make gives it the spec that the render and
    # close checks remake it from. Rendering is checked at one noise level: noise does not reach render().
    env = gym.make(
        BIMANUAL_INSERTION_ID,
        obs_type=obs_type,
        noise=noise,
        observation_width=32,
        observation_height=24,
        visualization_width=64,
        visualization_height=48,
    )
    try:
        env.reset(seed=0)  # check_env's first reset is unseeded: seeded here, every run checks the same states
        check_env(env.unwrapped, skip_render_check=noise != "none")
    finally:
        env.close()


@pytest.mark.parametrize("goal", GOAL_NAMES)
@pytest.mark.parametrize("obs_type", PUSHT_OBS_TYPES)
def test_pusht_goal_env_passes_gymnasium_check_env(obs_type, goal):
    # gym-pusht lists the "human" render mode (a pygame window) unless MUJOCO_GL=egl, and check_env would
    # open it: the render check runs only where "rgb_array" is the one mode.
    env = gym.make(PUSHT_GOAL_ID, goal=goal, obs_type=obs_type)
    try:
        env.reset(seed=0)  # check_env's first reset is unseeded: seeded here, every run checks the same states
        check_env(env.unwrapped, skip_render_check=env.metadata["render_modes"] != ["rgb_array"])
    finally:
        env.close()
