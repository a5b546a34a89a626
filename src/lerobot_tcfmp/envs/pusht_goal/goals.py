"""Goal poses of the two-goal PushT and the instructions that name them.

A goal is the pose `(x, y, theta)` of the green target T in gym-pusht's 512 x 512 world (pixels,
y pointing down the rendered image, theta in radians). gym-pusht fixes it at (256, 256, pi/4) in
`PushTEnv._setup`; the moved-goal demonstrations (`pusht_keypoint_x356_y356.zarr`) were recorded
with it at (356, 356, pi/4), the lower right of the image.

`INSTRUCTIONS` are the task strings of the converted two-goal dataset (one per goal, seen in
training); `PARAPHRASES` name the same goals in words never used in training (evaluation only).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

CENTRE = "centre"
LOWER_RIGHT = "lower_right"
# gym-pusht's own goal, exactly as `PushTEnv._setup` writes it.
GOAL_POSES: dict[str, tuple[float, float, float]] = {
    CENTRE: (256.0, 256.0, math.pi / 4),
    LOWER_RIGHT: (356.0, 356.0, math.pi / 4),
}
GOAL_NAMES = tuple(GOAL_POSES)

INSTRUCTIONS: dict[str, str] = {
    CENTRE: "Push the T-shaped block onto the target in the centre.",
    LOWER_RIGHT: "Push the T-shaped block onto the target at the lower right.",
}
# The goal-agnostic task string of the hub dataset `lerobot/pusht`: the instruction of a goal
# given as an explicit pose.
GENERIC_INSTRUCTION = "Push the T-shaped block onto the T-shaped target."

PARAPHRASES: dict[str, tuple[str, ...]] = {
    CENTRE: (
        "Move the T block to the middle of the table.",
        "Slide the grey T into the green outline at the center.",
        "Put the T piece on the goal in the middle.",
    ),
    LOWER_RIGHT: (
        "Move the T block to the bottom right corner.",
        "Slide the grey T into the green outline in the lower right.",
        "Put the T piece on the goal near the bottom right.",
    ),
}


def other_goal(name: str) -> str:
    """The named goal that is not `name` ("centre" <-> "lower_right")."""
    if name not in GOAL_POSES:
        raise ValueError(f"goal must be one of {list(GOAL_NAMES)}, got {name!r}")
    return LOWER_RIGHT if name == CENTRE else CENTRE


def resolve_goal(goal: str | Sequence[float]) -> tuple[str | None, np.ndarray]:
    """Name and pose of a goal given by name, by an explicit pose, or by a pose written as a string.

    Args:
        goal: "centre", "lower_right", an `(x, y, theta)` sequence, or that pose as a string
            ("356,356,0.785", "(356, 356, 0.785)" or "[356, 356, 0.785]", as `--env.goal=` passes it).

    Returns:
        (name, pose): the goal's name (None for a pose that is not a named goal's) and its
        (3,) float64 pose x, y, theta.

    Raises:
        ValueError: an unknown name, a pose that is not 3 finite numbers, or x, y outside [0, 512].
    """
    if isinstance(goal, str):
        text = goal.strip()
        if text in GOAL_POSES:
            return text, np.array(GOAL_POSES[text], dtype=np.float64)
        parts = [p for p in text.strip("()[] ").replace(",", " ").split()]
        try:
            goal = [float(p) for p in parts]
        except ValueError:
            raise ValueError(
                f"goal must be one of {list(GOAL_NAMES)} or a pose 'x,y,theta' (pixels, pixels, radians), "
                f"got {text!r}: pass e.g. goal='lower_right' or goal=(356, 356, 0.785)"
            ) from None
    try:
        pose = np.asarray(goal, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"goal pose must be 3 numbers (x, y, theta), got {goal!r}") from None
    if pose.shape != (3,):
        raise ValueError(
            f"goal pose must be 3 numbers (x, y, theta), got {pose.size} ({goal!r}): "
            f"pass (x, y, theta) in pixels, pixels, radians, or one of {list(GOAL_NAMES)}"
        )
    if not np.isfinite(pose).all() or not (0 <= pose[0] <= 512 and 0 <= pose[1] <= 512):
        raise ValueError(f"goal pose must be finite with x, y in [0, 512] (gym-pusht's world), got {goal!r}")
    for name, named_pose in GOAL_POSES.items():
        if np.array_equal(pose, named_pose):
            return name, pose
    return None, pose


def goal_instruction(name: str | None) -> str:
    """The training instruction of a named goal; the generic PushT instruction for an unnamed pose."""
    return INSTRUCTIONS[name] if name is not None else GENERIC_INSTRUCTION
