"""Simulated tasks. Importing this package registers, without importing MuJoCo:

- the gym id `lerobot_tcfmp/BimanualInsertion-v0` (entry point string, so MuJoCo loads on
  `gym.make`), and
- the LeRobot env type `bimanual_insertion` (`BimanualInsertionEnvConfig`),
- the gym id `lerobot_tcfmp/PushTGoal-v0` (gym-pusht's PushT with a configurable goal; gym-pusht
  and pygame load on `gym.make`), and
- the LeRobot env type `pusht_goal` (`PushTGoalEnvConfig`).
"""

import os

# Headless rendering by default (EGL, whose Mesa software path works without a GPU; MUJOCO_GL=osmesa
# also works on a CPU machine). MuJoCo reads this once, when it is first imported, so it is set here,
# the one place: every module of this package that imports MuJoCo is inside `lerobot_tcfmp.envs`, so
# this runs first. An explicit user setting wins.
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
from gymnasium.envs.registration import registry  # noqa: E402

from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH, TASK  # noqa: E402
from lerobot_tcfmp.envs.configs import BimanualInsertionEnvConfig, PushTGoalEnvConfig  # noqa: E402

BIMANUAL_INSERTION_ID = f"lerobot_tcfmp/{TASK}"  # lerobot_tcfmp/BimanualInsertion-v0
PUSHT_GOAL_ID = "lerobot_tcfmp/PushTGoal-v0"

if BIMANUAL_INSERTION_ID not in registry:
    gym.register(
        id=BIMANUAL_INSERTION_ID,
        entry_point="lerobot_tcfmp.envs.bimanual_insertion.env:BimanualInsertionEnv",
        max_episode_steps=EPISODE_LENGTH,
    )

if PUSHT_GOAL_ID not in registry:
    gym.register(
        id=PUSHT_GOAL_ID,
        entry_point="lerobot_tcfmp.envs.pusht_goal.env:PushTGoalEnv",
        max_episode_steps=300,  # as gym_pusht/PushT-v0
    )

__all__ = ["BIMANUAL_INSERTION_ID", "PUSHT_GOAL_ID", "BimanualInsertionEnvConfig", "PushTGoalEnvConfig"]
