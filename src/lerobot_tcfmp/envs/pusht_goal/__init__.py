"""Two-goal PushT: gym-pusht's env with a configurable goal (`env.PushTGoalEnv`) and the goals'
poses and instructions (`goals`).

Importing this package does not import gym-pusht or pygame (only `env` does). The gym id
`lerobot_tcfmp/PushTGoal-v0` and the LeRobot env type `pusht_goal` are registered by
`lerobot_tcfmp.envs`.
"""

from lerobot_tcfmp.envs.pusht_goal.goals import (
    CENTRE,
    GOAL_NAMES,
    GOAL_POSES,
    INSTRUCTIONS,
    LOWER_RIGHT,
    PARAPHRASES,
    resolve_goal,
)

__all__ = ["CENTRE", "GOAL_NAMES", "GOAL_POSES", "INSTRUCTIONS", "LOWER_RIGHT", "PARAPHRASES", "resolve_goal"]
