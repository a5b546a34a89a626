"""Discovery shim: LeRobot imports distributions named `lerobot_policy_*` by that name (see pyproject.toml)."""

import lerobot_tcfmp  # noqa: F401  (registers the `tcfmp` policy and the `bimanual_insertion` env)
