"""Evaluate one LeRobot checkpoint in a LeRobot env with LeRobot's own eval code, in-process.

Built the way `lerobot.scripts.lerobot_eval.eval_main` builds its run (make_env -> make_policy ->
make_pre_post_processors with the device / rename overrides -> make_env_pre_post_processors ->
`eval_policy_all` under `torch.no_grad()`), minus videos and the output directory: no episode is
rendered. The envs are a SyncVectorEnv (`use_async_envs=False`) and rollouts are seeded
`start_seed, start_seed + 1, ...` (`EVAL_START_SEED` in every benchmark), so every checkpoint of every
method starts from the same states. LeRobot's per-step tqdm bars are hidden (`quiet_progress_bars`):
a benchmark logs one line per checkpoint instead of thousands of bar updates. Used by `pusht.py`
(gym-pusht, two-goal PushT) and `benchmarks/insertion_comparison.py`
(bimanual insertion).
"""

from __future__ import annotations

import contextlib
import logging
import time
from pathlib import Path

logger = logging.getLogger(__name__)

EVAL_START_SEED = 100_000  # the first evaluation seed of every benchmark
EVAL_BATCH_SIZE = 10  # envs stepped together


def apply_policy_overrides(policy_cfg, overrides: dict | None) -> None:
    """Replace saved config fields of a loaded checkpoint (e.g. its sampler) and re-run the config's own
    validation; ValueError naming a field the config does not have."""
    for field, value in (overrides or {}).items():
        if not hasattr(policy_cfg, field):
            raise ValueError(f"{type(policy_cfg).__name__} has no field {field!r} to override")
        setattr(policy_cfg, field, value)
    if overrides:
        policy_cfg.__post_init__()


@contextlib.contextmanager
def quiet_progress_bars():
    """Within the block, `lerobot_eval`'s tqdm bars are disabled; restored on exit.

    Why a wrapper: lerobot_eval calls `trange(..., disable=inside_slurm())`, an explicit argument, so
    TQDM_DISABLE cannot turn them off, and in a log file each bar update is a line (about 10 000 per
    evaluation). Display only: `trange` yields the same range.
    """
    import tqdm

    from lerobot.scripts import lerobot_eval

    original = lerobot_eval.trange

    def quiet_trange(*args, **kwargs):
        return tqdm.trange(*args, **{**kwargs, "disable": True})

    lerobot_eval.trange = quiet_trange
    try:
        yield
    finally:
        lerobot_eval.trange = original


def evaluate_in_env(
    pretrained_dir: str | Path,
    env_cfg,
    *,
    n_episodes: int,
    batch_size: int,
    start_seed: int,
    device: str = "cpu",
    policy_overrides: dict | None = None,
    make_envs=None,
    prepare_policy=None,
) -> dict:
    """Roll out the policy saved in `pretrained_dir` for `n_episodes` episodes of the LeRobot env
    `env_cfg` (an `EnvConfig` with one task), seeded `start_seed, start_seed + 1, ...`; `make_envs(env_cfg,
    n_envs)` replaces LeRobot's `make_env` (same return value, e.g. vector envs of wrapped envs).

    Returns a dict with `avg_max_reward`, `pc_success`, `avg_sum_reward` (as lerobot-eval reports
    them), `max_rewards`, `sum_rewards`, `successes`, `seeds` (one entry per episode), `eval_s`
    (wall time of `eval_policy_all`), `eval_ep_s` (eval_s / episodes) and `load_s` (env + policy
    construction, not counted in eval_s). `policy_overrides` replaces saved config fields for this
    evaluation only (e.g. `{"solver": "euler", "num_inference_steps": 5}`), as `--policy.<field>=`
    does for lerobot-eval. `prepare_policy(policy)`, if given, is called on the loaded policy before the
    rollouts (e.g. to replace how it executes its chunks); the policy must stay a `PreTrainedPolicy`.
    """
    import torch

    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs import close_envs, make_env, make_env_pre_post_processors
    from lerobot.policies import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import eval_policy_all
    from lerobot.utils.import_utils import register_third_party_plugins
    from lerobot.utils.random_utils import set_seed

    register_third_party_plugins()
    pretrained_dir = Path(pretrained_dir)
    t_load = time.perf_counter()
    batch_size = max(1, min(batch_size, n_episodes))

    policy_cfg = PreTrainedConfig.from_pretrained(pretrained_dir)
    policy_cfg.pretrained_path = pretrained_dir
    policy_cfg.device = device
    apply_policy_overrides(policy_cfg, policy_overrides)

    set_seed(start_seed)  # eval_main seeds torch/numpy with --seed, which is also the first env seed
    envs = (
        make_envs(env_cfg, n_envs=batch_size)
        if make_envs is not None
        else make_env(env_cfg, n_envs=batch_size, use_async_envs=False)
    )
    try:
        policy = make_policy(cfg=policy_cfg, env_cfg=env_cfg, rename_map={})
        policy.eval()
        if prepare_policy is not None:
            prepare_policy(policy)
        preprocessor, postprocessor = make_pre_post_processors(
            policy_cfg=policy_cfg,
            pretrained_path=policy_cfg.pretrained_path,
            preprocessor_overrides={
                "device_processor": {"device": str(policy.config.device)},
                "rename_observations_processor": {"rename_map": {}},
            },
        )
        env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy_cfg)
        load_s = time.perf_counter() - t_load
        with torch.no_grad(), quiet_progress_bars():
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
    if len(info["per_task"]) != 1:
        raise RuntimeError(f"{env_cfg.type} should be one task, eval_policy_all returned {len(info['per_task'])}")
    metrics = info["per_task"][0]["metrics"]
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
        pretrained_dir,
        result["avg_max_reward"],
        result["pc_success"],
        result["eval_ep_s"],
    )
    return result
