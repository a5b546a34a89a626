"""The 16-value `environment_state` that gym-pusht observes, computed from stored PushT states.

gym-pusht's `environment_state_agent_pos` observation is `PushTEnv.get_keypoints(block_shapes)`
flattened: the 4 corners of each of the T's two rectangles (8 points, [x0, y0, x1, y1, ...]),
each a local vertex rotated by the block angle and shifted by the block body's position. These
are not the 9 points of the Diffusion Policy env stored in the zarr `data/keypoint`.

The local vertices are read off the shapes that gym-pusht's own `PushTEnv.add_tee` builds (no
copied constants). A stored state `(agent x, agent y, block x, block y, block angle)` is the
block body's position and angle as gym-pusht reports them, so the observation for a state is
`R(angle) @ vertex + (block x, block y)`. `set_env_to_state` puts a gym-pusht env into exactly
that configuration (angle before position, as the data was recorded; gym-pusht's own
`reset_to_state` sets them the other way round and then steps the physics once).
"""

from __future__ import annotations

import functools

import numpy as np

NUM_KEYPOINTS = 8
ENV_STATE_DIM = 2 * NUM_KEYPOINTS  # 16


@functools.cache
def tee_local_vertices() -> np.ndarray:
    """(8, 2) float64 vertices of the T in its body frame, in `PushTEnv.get_keypoints` order."""
    import pymunk
    from gym_pusht.envs.pusht import PushTEnv

    _, shapes = PushTEnv.add_tee(pymunk.Space(), (0, 0), 0)
    vertices = np.array([[v.x, v.y] for shape in shapes for v in shape.get_vertices()], dtype=np.float64)
    vertices.setflags(write=False)
    return vertices


def keypoints_from_block_pose(block_pose: np.ndarray) -> np.ndarray:
    """gym-pusht keypoints of the T for block poses.

    Args:
        block_pose: (..., 3) block x, block y, block angle (radians).

    Returns:
        (..., 16) float64 keypoints [x0, y0, ..., x7, y7].
    """
    block_pose = np.asarray(block_pose, dtype=np.float64)
    if block_pose.shape[-1] != 3:
        raise ValueError(f"block_pose must have shape (..., 3), got {block_pose.shape}")
    vertices = tee_local_vertices()  # (8, 2)
    cos = np.cos(block_pose[..., 2])[..., None]  # (..., 1)
    sin = np.sin(block_pose[..., 2])[..., None]
    vx, vy = vertices[:, 0], vertices[:, 1]  # (8,)
    # Same arithmetic as pymunk's Vec2d.rotated followed by + body.position.
    x = vx * cos - vy * sin + block_pose[..., 0:1]  # (..., 8)
    y = vx * sin + vy * cos + block_pose[..., 1:2]  # (..., 8)
    keypoints = np.stack([x, y], axis=-1)  # (..., 8, 2)
    return keypoints.reshape(*block_pose.shape[:-1], ENV_STATE_DIM)  # (..., 8, 2) -> (..., 16)


def keypoints_from_state(state: np.ndarray) -> np.ndarray:
    """`observation.environment_state` for PushT states.

    Args:
        state: (..., 5) agent x, agent y, block x, block y, block angle (zarr `data/state`).

    Returns:
        (..., 16) float32 keypoints, as gym-pusht's `environment_state_agent_pos` observes them.
    """
    state = np.asarray(state)
    if state.shape[-1] != 5:
        raise ValueError(f"state must have shape (..., 5), got {state.shape}")
    return keypoints_from_block_pose(state[..., 2:5]).astype(np.float32)


def set_env_to_state(env, state: np.ndarray) -> None:
    """Put a reset gym-pusht `PushTEnv` (or a wrapper of one) into a stored state, without physics.

    The block angle is set before its position so that the block body ends up exactly at the
    stored pose (gym-pusht's `reset_to_state` does the reverse, which moves the body when its
    centre of gravity is not at its origin, and then steps the physics, which moves the block
    when the agent touches it). `env.get_obs()` and the rendered frame then show the state as
    recorded.

    Args:
        env: A gym-pusht env on which `reset()` has been called.
        state: (5,) agent x, agent y, block x, block y, block angle.
    """
    pusht = env.unwrapped
    state = np.asarray(state, dtype=np.float64)
    if state.shape != (5,):
        raise ValueError(f"state must have shape (5,), got {state.shape}")
    pusht.agent.position = (float(state[0]), float(state[1]))
    pusht.block.angle = float(state[4])
    pusht.block.position = (float(state[2]), float(state[3]))
    # Refresh the shapes' cached world geometry (rendering and collision queries use it; pymunk
    # otherwise updates it only on a physics step, which could push the block).
    pusht.space.reindex_shapes_for_body(pusht.agent)
    pusht.space.reindex_shapes_for_body(pusht.block)
