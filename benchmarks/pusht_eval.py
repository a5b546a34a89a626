"""Evaluate one LeRobot checkpoint in gym-pusht with LeRobot's own eval code, in-process.

Built the way `lerobot.scripts.lerobot_eval.eval_main` builds its run (make_env -> make_policy ->
make_pre_post_processors with the device / rename overrides -> make_env_pre_post_processors ->
`eval_policy_all` under `torch.no_grad()`), minus videos and the output directory: no episode is
rendered. The envs are a SyncVectorEnv (`use_async_envs=False`; the async one cannot import gym_pusht
in 0.6.1's forkserver workers) and rollouts are seeded `start_seed, start_seed + 1, ...`, so every
checkpoint of every method starts from the same PushT states.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

logger = logging.getLogger(__name__)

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


def _silence_eval_progress_bars() -> None:
    """Hide lerobot_eval's per-step tqdm bars (`disable=inside_slurm()` is explicit: TQDM_DISABLE is ignored).

    Display only: `trange` still yields the same range. Per-checkpoint progress is logged instead.
    """
    import tqdm
    from lerobot.scripts import lerobot_eval

    if getattr(lerobot_eval.trange, "_silenced", False):
        return

    def quiet_trange(*args, **kwargs):
        kwargs["disable"] = True
        return tqdm.trange(*args, **kwargs)

    quiet_trange._silenced = True
    lerobot_eval.trange = quiet_trange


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
    """Roll out the policy saved in `pretrained_dir` for `n_episodes` PushT episodes.

    Returns a dict with `avg_max_reward`, `pc_success`, `avg_sum_reward` (as lerobot-eval reports
    them), `max_rewards`, `sum_rewards`, `successes`, `seeds` (one entry per episode), `eval_s`
    (wall time of `eval_policy_all`), `eval_ep_s` (eval_s / episodes) and `load_s` (env + policy
    construction, not counted in eval_s). `policy_overrides` replaces saved config fields for this
    evaluation only (e.g. `{"solver": "euler", "num_inference_steps": 5}`), as `--policy.<field>=`
    does for lerobot-eval. `env_cfg` replaces the mode's gym-pusht config (e.g. the two-goal
    `PushTGoalEnvConfig`), and `make_envs(env_cfg, n_envs)` LeRobot's `make_env` (it must return the
    same `{suite: {0: SyncVectorEnv}}`, e.g. of wrapped envs).
    """
    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs import close_envs, make_env, make_env_pre_post_processors
    from lerobot.policies import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import eval_policy_all
    from lerobot.utils.import_utils import register_third_party_plugins
    from lerobot.utils.random_utils import set_seed

    register_third_party_plugins()
    if not progress:
        _silence_eval_progress_bars()
    pretrained_dir = Path(pretrained_dir)
    t_load = time.perf_counter()
    batch_size = max(1, min(batch_size, n_episodes))

    env_cfg = env_cfg if env_cfg is not None else make_pusht_env_config(mode, episode_length)
    policy_cfg = PreTrainedConfig.from_pretrained(pretrained_dir)
    policy_cfg.pretrained_path = pretrained_dir
    policy_cfg.device = device
    for field, value in (policy_overrides or {}).items():
        if not hasattr(policy_cfg, field):
            raise ValueError(f"{type(policy_cfg).__name__} has no field {field!r} to override")
        setattr(policy_cfg, field, value)
    if policy_overrides:
        policy_cfg.__post_init__()  # the config's own validation of the overridden values

    set_seed(start_seed)  # eval_main seeds torch/numpy with --seed, which is also the first env seed
    if make_envs is not None:
        envs = make_envs(env_cfg, n_envs=batch_size)
    else:
        envs = make_env(env_cfg, n_envs=batch_size, use_async_envs=False)
    try:
        policy = make_policy(cfg=policy_cfg, env_cfg=env_cfg, rename_map={})
        policy.eval()
        preprocessor, postprocessor = make_pre_post_processors(
            policy_cfg=policy_cfg,
            pretrained_path=policy_cfg.pretrained_path,
            preprocessor_overrides={
                "device_processor": {"device": str(policy.config.device)},
                "rename_observations_processor": {"rename_map": {}},
            },
        )
        env_preprocessor, env_postprocessor = make_env_pre_post_processors(
            env_cfg=env_cfg, policy_cfg=policy_cfg
        )
        load_s = time.perf_counter() - t_load
        with torch.no_grad():
            info = eval_policy_all(
                envs=envs,
                policy=policy,
                env_preprocessor=env_preprocessor,
                env_postprocessor=env_postprocessor,
                preprocessor=preprocessor,
                postprocessor=postprocessor,
                n_episodes=n_episodes,
                max_episodes_rendered=0,
                videos_dir=None,
                return_episode_data=False,
                start_seed=start_seed,
                max_parallel_tasks=1,
            )
    finally:
        close_envs(envs)

    overall = info["overall"]
    metrics = info["per_task"][0]["metrics"]
    if len(info["per_task"]) != 1:
        raise RuntimeError(f"PushT should be one task, eval_policy_all returned {len(info['per_task'])}")
    result = {
        "n_episodes": int(overall["n_episodes"]),
        "avg_max_reward": float(overall["avg_max_reward"]),
        "pc_success": float(overall["pc_success"]),
        "avg_sum_reward": float(overall["avg_sum_reward"]),
        "max_rewards": [float(x) for x in metrics["max_rewards"]],
        "sum_rewards": [float(x) for x in metrics["sum_rewards"]],
        "successes": [bool(x) for x in metrics["successes"]],
        "seeds": list(range(start_seed, start_seed + int(overall["n_episodes"]))),
        "eval_s": float(overall["eval_s"]),
        "eval_ep_s": float(overall["eval_ep_s"]),
        "load_s": load_s,
        "eval_batch_size": batch_size,
    }
    logger.info(
        "%s: avg max reward %.3f, success %.1f%%, %.2f s per episode",
        pretrained_dir, result["avg_max_reward"], result["pc_success"], result["eval_ep_s"],
    )
    return result
