"""Discovery shim: LeRobot imports distributions named `lerobot_policy_*` by that name (see pyproject.toml).

Importing it imports `lerobot_tcfmp`, which registers:

- the policy types `tcfmp` (TC-FMP) and `sfp` (the Streaming Flow Policy baseline), and the optimiser
  type `tcfmp_adamw` (their training preset);
- the LeRobot env types `bimanual_insertion` and `pusht_goal`, and their gym ids
  `lerobot_tcfmp/BimanualInsertion-v0` and `lerobot_tcfmp/PushTGoal-v0`.
"""

import lerobot_tcfmp  # noqa: F401  (registers the policies, the optimiser preset and the envs listed above)
