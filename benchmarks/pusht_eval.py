"""Evaluate one LeRobot checkpoint in gym-pusht with LeRobot's own eval code (`checkpoint_eval.py`).

The envs are a SyncVectorEnv (the async one cannot import gym_pusht in 0.6.1's forkserver workers) and
rollouts are seeded `start_seed, start_seed + 1, ...`, so every checkpoint of every method starts from
the same PushT states.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from checkpoint_eval import evaluate_in_env  # noqa: E402

# gym-pusht observation types per benchmark mode (`--env.obs_type` of lerobot-eval).
OBS_TYPES = {"state": "environment_state_agent_pos", "image": "pixels_agent_pos"}
# The converted demonstrations hold 96 x 96 frames; LeRobot's PushtEnv config defaults to 384 x 384.
PUSHT_IMAGE_SIZE = 96
EVAL_START_SEED = 100_000
EVAL_BATCH_SIZE = 10
PUSHT_EPISODE_LENGTH = 300  # LeRobot's PushtEnv default (max steps per episode)


def make_pusht_env_config(mode: str, episode_length: int = PUSHT_EPISODE_LENGTH):
    """LeRobot's `PushtEnv` config for a benchmark mode ("state" or "image")."""
    from lerobot.envs.configs import PushtEnv

    if mode not in OBS_TYPES:
        raise ValueError(f"mode must be one of {sorted(OBS_TYPES)}, got {mode!r}")
    return PushtEnv(
        obs_type=OBS_TYPES[mode],
        observation_height=PUSHT_IMAGE_SIZE,
        observation_width=PUSHT_IMAGE_SIZE,
        episode_length=episode_length,
    )


def evaluate_checkpoint(
    pretrained_dir: str | Path,
    mode: str,
    *,
    n_episodes: int,
    batch_size: int = EVAL_BATCH_SIZE,
    start_seed: int = EVAL_START_SEED,
    device: str = "cpu",
    episode_length: int = PUSHT_EPISODE_LENGTH,
    progress: bool = False,
    policy_overrides: dict | None = None,
    env_cfg=None,
    make_envs=None,
) -> dict:
    """Roll out the policy saved in `pretrained_dir` for `n_episodes` PushT episodes of benchmark `mode`
    ("state" or "image"); the returned numbers are `checkpoint_eval.evaluate_in_env`'s. `env_cfg` replaces
    the mode's gym-pusht config (e.g. the two-goal `PushTGoalEnvConfig`), and `make_envs(env_cfg, n_envs)`
    LeRobot's `make_env` (it must return the same `{suite: {0: SyncVectorEnv}}`, e.g. of wrapped envs)."""
    return evaluate_in_env(
        pretrained_dir, env_cfg if env_cfg is not None else make_pusht_env_config(mode, episode_length),
        n_episodes=n_episodes, batch_size=batch_size, start_seed=start_seed, device=device, progress=progress,
        policy_overrides=policy_overrides, make_envs=make_envs,
    )
