"""Simulated tasks. Importing this package registers, without importing MuJoCo:

- the gym id `lerobot_tcfmp/BimanualInsertion-v0` (entry point string, so MuJoCo loads on
  `gym.make`), and
- the LeRobot env type `bimanual_insertion` (`BimanualInsertionEnvConfig`).
"""

import os

# Headless rendering by default (EGL; MUJOCO_GL=osmesa also works on a CPU machine). MuJoCo
# reads this once, when it is first imported, so it is set here, before anything imports it;
# an explicit user setting wins.
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
from gymnasium.envs.registration import registry  # noqa: E402

from lerobot_tcfmp.envs.configs import BimanualInsertionEnvConfig  # noqa: E402

BIMANUAL_INSERTION_ID = "lerobot_tcfmp/BimanualInsertion-v0"

if BIMANUAL_INSERTION_ID not in registry:
    gym.register(
        id=BIMANUAL_INSERTION_ID,
        entry_point="lerobot_tcfmp.envs.bimanual_insertion.env:BimanualInsertionEnv",
        max_episode_steps=300,
    )

__all__ = ["BIMANUAL_INSERTION_ID", "BimanualInsertionEnvConfig"]
