"""Goal names and poses: a bad goal is a clear error, from gym.make and from the EnvConfig."""

import gymnasium as gym
import pytest

import lerobot_tcfmp  # noqa: F401  (registers lerobot_tcfmp/PushTGoal-v0 and pusht_goal)
from lerobot_tcfmp.envs import PUSHT_GOAL_ID
from lerobot_tcfmp.envs.configs import PushTGoalEnvConfig


@pytest.mark.parametrize(
    "goal,match",
    [
        ("upper_left", "must be one of \\['centre', 'lower_right'\\]"),
        ((356, 356), "3 numbers"),
        ("356,356", "3 numbers"),
        ((1, 2, 3, 4), "3 numbers"),
        ((900, 10, 0), "\\[0, 512\\]"),
        ((float("nan"), 10, 0), "finite"),
    ],
)
def test_bad_goal_is_a_clear_error(goal, match):
    with pytest.raises(ValueError, match=match):
        gym.make(PUSHT_GOAL_ID, goal=goal)
    if isinstance(goal, str):
        with pytest.raises(ValueError, match="env.goal"):
            PushTGoalEnvConfig(goal=goal)
