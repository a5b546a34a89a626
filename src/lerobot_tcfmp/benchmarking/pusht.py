"""The PushT comparison (TC-FMP paper, Table I): its methods, prompts and budgets, and one checkpoint
evaluated in gym-pusht with LeRobot's own eval code (`checkpoint_eval.py`).

Shared by `benchmarks/pusht_comparison.py` (the runner), `two_goal.py`, `main_job.py`, `sampler_sweep.py`,
`latency.py` and the report. The envs are a SyncVectorEnv (the async one cannot import gym_pusht in
0.6.1's forkserver workers) and rollouts are seeded `start_seed, start_seed + 1, ...`, so every
checkpoint of every method starts from the same PushT states.
"""

from __future__ import annotations

import json
from pathlib import Path

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT
from lerobot_tcfmp.benchmarking.runs import policy_flags
from lerobot_tcfmp.compat import pusht_env_config
from lerobot_tcfmp.rollout.evaluate import EVAL_BATCH_SIZE, EVAL_START_SEED, evaluate_in_env

# The TC-FMP paper's PushT prompts P1..P4, most abstract first (method -> instruction).
PROMPTS = {
    "tcfmp_p1": "Push the block to goal zone.",
    "tcfmp_p2": "Push the gray block to goal zone.",
    "tcfmp_p3": "Push the gray block to goal zone in green.",
    "tcfmp_p4": "Push the T-shaped gray block to goal zone in green.",
}
METHODS = (*PROMPTS, "fmp", "sfp", "diffusion")
SFP_HIDDEN_DIMS = [512, 512, 512]
PUSHT_HORIZONS = {"n_obs_steps": 2, "horizon": 16, "n_action_steps": 8}  # SFP and DP (TC-FMP: its config)
MODE_CONFIGS = {
    "state": REPO_ROOT / "configs/pusht_state_cpu.json",
    "image": REPO_ROOT / "configs/pusht_image.json",
}
# gym-pusht observation types per benchmark mode (`--env.obs_type` of lerobot-eval).
OBS_TYPES = {"state": "environment_state_agent_pos", "image": "pixels_agent_pos"}
PUSHT_EPISODE_LENGTH = 300  # LeRobot's PushtEnv default (max steps per episode)


def mode_defaults(mode: str) -> dict:
    """Widths, batch size and steps of the mode's TC-FMP config: the budget every method gets."""
    cfg = json.loads(MODE_CONFIGS[mode].read_text())
    return {
        "down_dims": list(cfg["policy"]["down_dims"]),
        "batch_size": int(cfg["batch_size"]),
        "steps": int(cfg["steps"]),
    }


def method_flags(
    method: str,
    mode: str,
    down_dims: list[int],
    diffusion_inference_steps: int | None,
    sfp_hidden_dims: list[int] = SFP_HIDDEN_DIMS,
) -> list[str]:
    """`tcfmp-train` policy flags of a method (everything except data, budget and output)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    return policy_flags(
        method,
        MODE_CONFIGS[mode],
        down_dims,
        PUSHT_HORIZONS,
        diffusion_inference_steps,
        sfp_hidden_dims,
        crop_shape=[84, 84] if mode == "image" else None,
        instruction=PROMPTS.get(method),
    )


def make_pusht_env_config(mode: str, episode_length: int = PUSHT_EPISODE_LENGTH):
    """LeRobot's gym-pusht env config for a benchmark mode ("state" or "image"), 96 x 96 observations."""
    if mode not in OBS_TYPES:
        raise ValueError(f"mode must be one of {sorted(OBS_TYPES)}, got {mode!r}")
    return pusht_env_config(OBS_TYPES[mode], episode_length=episode_length)


def evaluate_checkpoint(
    pretrained_dir: str | Path,
    mode: str,
    *,
    n_episodes: int,
    batch_size: int = EVAL_BATCH_SIZE,
    start_seed: int = EVAL_START_SEED,
    device: str = "cpu",
    episode_length: int = PUSHT_EPISODE_LENGTH,
    policy_overrides: dict | None = None,
    env_cfg=None,
    make_envs=None,
) -> dict:
    """Roll out the policy saved in `pretrained_dir` for `n_episodes` PushT episodes of benchmark `mode`
    ("state" or "image"); the returned numbers are `checkpoint_eval.evaluate_in_env`'s. `env_cfg` replaces
    the mode's gym-pusht config (e.g. the two-goal `PushTGoalEnvConfig`), and `make_envs(env_cfg, n_envs)`
    LeRobot's `make_env` (it must return the same `{suite: {0: SyncVectorEnv}}`, e.g. of wrapped envs)."""
    return evaluate_in_env(
        pretrained_dir,
        env_cfg if env_cfg is not None else make_pusht_env_config(mode, episode_length),
        n_episodes=n_episodes,
        batch_size=batch_size,
        start_seed=start_seed,
        device=device,
        policy_overrides=policy_overrides,
        make_envs=make_envs,
    )
