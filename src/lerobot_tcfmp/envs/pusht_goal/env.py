"""gym-pusht's PushT with the goal pose as a parameter: `lerobot_tcfmp/PushTGoal-v0`.

`PushTGoalEnv` subclasses gym-pusht's `PushTEnv` and changes one thing: after gym-pusht's own
`_setup` (which builds the walls, agent and block and fixes the goal at (256, 256, pi/4)) it sets
`goal_pose` to the configured pose. Everything else is gym-pusht's code: physics, observations,
reward `clip(coverage / 0.95, 0, 1)`, success and termination at coverage > 0.95, and rendering,
which draws the green target at `goal_pose`. With `goal="centre"` the env is gym-pusht's PushT-v0
exactly (tests/envs/pusht_goal/test_env.py compares them step by step).

It adds the attributes LeRobot's rollout reads: `task` (the gym id's name) and `task_description`
(the instruction: the named goal's, `goals.INSTRUCTIONS`, unless one is given).

    import gymnasium as gym, lerobot_tcfmp
    env = gym.make("lerobot_tcfmp/PushTGoal-v0", goal="lower_right", obs_type="environment_state_agent_pos")
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import pymunk
from gym_pusht.envs.pusht import PushTEnv, pymunk_to_shapely

from lerobot_tcfmp.envs.pusht_goal.goals import CENTRE, goal_instruction, resolve_goal

TASK = "PushTGoal-v0"


class PushTGoalEnv(PushTEnv):
    """gym-pusht's `PushTEnv` with a configurable goal pose.

    Args:
        goal: "centre" (gym-pusht's (256, 256, pi/4)), "lower_right" (356, 356, pi/4) or an explicit
            `(x, y, theta)` (pixels, pixels, radians); see `goals.resolve_goal`.
        instruction: `task_description`; default the named goal's instruction (the generic PushT
            instruction for an explicit pose). "" is allowed (the null condition of a text policy).
        **kwargs: gym-pusht's `PushTEnv` keywords (`obs_type`, `render_mode`, `observation_width`, ...).
    """

    def __init__(self, goal: str | Sequence[float] = CENTRE, instruction: str | None = None, **kwargs):
        self.goal_name, self._goal = resolve_goal(goal)
        if instruction is not None and not isinstance(instruction, str):
            raise TypeError(f"instruction must be a string or None, got {type(instruction).__name__}")
        super().__init__(**kwargs)
        self.task = TASK
        self.task_description = goal_instruction(self.goal_name) if instruction is None else instruction

    def _setup(self):
        super()._setup()
        self.goal_pose = self._goal.copy()  # (3,) float64, as gym-pusht's own np.array([256, 256, pi/4])


@functools.cache
def _tee_shapes() -> tuple:
    """The T's two pymunk polygons, built by gym-pusht's own `add_tee` (only their local vertices are used)."""
    _, shapes = PushTEnv.add_tee(pymunk.Space(), (0, 0), 0)
    return tuple(shapes)


def block_coverage(block_pose: Sequence[float], goal_pose: Sequence[float]) -> float:
    """Fraction of the goal T's area covered by the block, gym-pusht's `_get_coverage` for any goal.

    Args:
        block_pose: (3,) block body x, y, angle, as gym-pusht's `info["block_pose"]`.
        goal_pose: (3,) goal x, y, theta.

    Returns:
        Coverage in [0, 1]; the env's reward is `clip(coverage / 0.95, 0, 1)`, success is coverage > 0.95.
    """
    shapes = list(_tee_shapes())
    block_body = PushTEnv.get_goal_pose_body(np.asarray(block_pose, dtype=np.float64))
    goal_body = PushTEnv.get_goal_pose_body(np.asarray(goal_pose, dtype=np.float64))
    goal_geom = pymunk_to_shapely(goal_body, shapes)
    return float(goal_geom.intersection(pymunk_to_shapely(block_body, shapes)).area / goal_geom.area)
