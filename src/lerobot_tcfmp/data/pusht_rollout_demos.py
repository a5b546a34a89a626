"""A policy's own successful PushT episodes as demonstrations (filtered behaviour cloning).

The PushT human demonstrations stop short of gym-pusht's success: none reaches the success coverage 0.95
in its stored states (`benchmarks/pusht_data_check.py`, check 4), so a policy trained on them has never
seen the last part of the alignment, and the main job's failures are time-outs there
(`benchmarks/time_to_success.py`). This module rolls a trained policy out through LeRobot's eval code,
keeps the episodes that succeed and writes them as PushT episodes with the converter's features: the
agent position, the block's 16 keypoints computed from the recorded block pose with the same gym-pusht
geometry as the human data (`pusht_keypoints`), and the action sent to the env, observation t paired
with the action taken at t as in `lerobot/pusht`. `merge_with_demonstrations` then joins them to the
human demonstrations with LeRobot's own `merge_datasets`.

    python benchmarks/filtered_bc.py --run outputs/pusht_main_state_config_seed0 --episodes 200
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from lerobot_tcfmp.benchmarking.episode_recorder import SeededEpisodeRecorder, record_rollouts
from lerobot_tcfmp.data.atomic import atomic_dataset_root
from lerobot_tcfmp.data.merge import merge_new_episodes, merge_two_datasets, single_task
from lerobot_tcfmp.data.pusht_converter import PUSHT_FPS, pusht_features, write_episode
from lerobot_tcfmp.data.pusht_source import PushTEpisode

logger = logging.getLogger(__name__)

PUSHT_FEATURE_HINT = "convert the demonstrations with `tcfmp-convert-pusht --no-images --environment-state`"
ROLLOUT_OBS_TYPE = "environment_state_agent_pos"  # the state-mode observation the episodes are written with


class PushTTrajectoryRecorder(SeededEpisodeRecorder):
    """Records each seeded episode's gym-pusht state (agent x, y, block x, y, angle) before every step, the
    action of every step and whether it succeeded."""

    def start_episode(self, rec: dict, obs, info: dict) -> None:
        rec["states"] = [_state(info)]
        rec["actions"] = []
        rec["success"] = False

    def record_step(self, rec: dict, action, obs, reward: float, info: dict) -> None:
        rec["actions"].append(np.asarray(action, dtype=np.float32).reshape(2))
        rec["states"].append(_state(info))
        rec["success"] = rec["success"] or bool(info.get("is_success", False))


def _state(info: dict) -> np.ndarray:
    return np.concatenate([np.asarray(info["pos_agent"]), np.asarray(info["block_pose"])]).astype(np.float32)


def to_episode(rec: dict) -> PushTEpisode:
    """A recorded episode as a `PushTEpisode`: the state before each step with that step's action (the
    state after the last step, which has no action, is dropped)."""
    actions = np.stack(rec["actions"]) if rec["actions"] else np.zeros((0, 2), np.float32)
    states = np.stack(rec["states"][: len(actions)]) if len(actions) else np.zeros((0, 5), np.float32)
    return PushTEpisode(index=int(rec["seed"]), state=states, action=actions, image=None)


def collect_successful_episodes(
    pretrained_dir: str | Path,
    *,
    n_episodes: int,
    start_seed: int,
    max_steps: int = 300,
    batch_size: int = 50,
    device: str = "cpu",
) -> tuple[list[PushTEpisode], dict]:
    """Roll the policy in `pretrained_dir` out for `n_episodes` state-mode gym-pusht episodes (seeds
    `start_seed`...; at most `max_steps` steps each) and return its successful episodes, in seed order, with
    LeRobot's numbers of the rollout (`checkpoint_eval.evaluate_in_env`)."""
    from lerobot_tcfmp.compat import pusht_env_config

    records, numbers = record_rollouts(
        pretrained_dir,
        pusht_env_config(ROLLOUT_OBS_TYPE, episode_length=max_steps),
        PushTTrajectoryRecorder,
        n_episodes=n_episodes,
        start_seed=start_seed,
        batch_size=batch_size,
        device=device,
    )
    episodes = [to_episode(rec) for rec in records if rec["success"]]
    return episodes, numbers


def write_rollout_dataset(
    root: str | Path, episodes: list[PushTEpisode], *, instruction: str, repo_id: str = "local/pusht_rollouts"
) -> Path:
    """Write `episodes` as a state-mode PushT LeRobotDataset (the converter's features with
    `observation.environment_state`, every frame's task `instruction`) into the new directory `root`."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if not episodes:
        raise ValueError("no episodes to write: the policy succeeded in none of its rollouts")
    root = Path(root).expanduser().resolve()
    if root.exists():
        raise FileExistsError(f"Output root {root} already exists; delete it or pass another root.")
    with atomic_dataset_root(root) as tmp_root:
        dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=PUSHT_FPS,
            features=pusht_features(images=False, environment_state=True),
            root=tmp_root,
            robot_type="pusht",
            use_videos=False,
            image_writer_threads=0,
        )
        try:
            for episode in episodes:
                write_episode(dataset, episode, instruction, environment_state=True)
        finally:
            dataset.finalize()
    return root


def merge_with_demonstrations(
    demos_root: str | Path, rollouts_root: str | Path, root: str | Path, *, repo_id: str = "local/pusht_fbc"
) -> Path:
    """The human demonstrations in `demos_root` followed by the rollout episodes in `rollouts_root`, merged
    by LeRobot's `merge_datasets` into the new directory `root` (written atomically)."""
    return merge_two_datasets(
        demos_root,
        rollouts_root,
        root,
        repo_id=repo_id,
        feature_hint=PUSHT_FEATURE_HINT,
    )


def demonstrations_task(demos_root: str | Path) -> str:
    """The one task string of the demonstrations in `demos_root`."""
    return single_task(demos_root, "filtered BC here")


def build_filtered_bc_dataset(
    pretrained_dir: str | Path,
    demos_root: str | Path,
    root: str | Path,
    *,
    n_episodes: int,
    start_seed: int,
    max_steps: int = 300,
    batch_size: int = 50,
    device: str = "cpu",
) -> dict:
    """Collect the policy's successful episodes and merge them with the demonstrations into `root`, every
    rollout frame with the demonstrations' (single) task; returns a summary (rollout numbers, episodes kept,
    their lengths)."""
    instruction = demonstrations_task(demos_root)
    episodes, numbers = collect_successful_episodes(
        pretrained_dir,
        n_episodes=n_episodes,
        start_seed=start_seed,
        max_steps=max_steps,
        batch_size=batch_size,
        device=device,
    )
    root = merge_new_episodes(
        demos_root,
        root,
        lambda scratch: write_rollout_dataset(scratch, episodes, instruction=instruction),
        repo_id="local/pusht_fbc",
        feature_hint=PUSHT_FEATURE_HINT,
    )
    lengths = [len(e) for e in episodes]
    logger.info("Kept %d of %d rollouts (lengths %s) and merged them into %s", len(episodes), n_episodes, lengths, root)
    return {
        "rollout_episodes": n_episodes,
        "rollout_start_seed": start_seed,
        "rollout_max_steps": max_steps,
        "rollout_pc_success": numbers["pc_success"],
        "rollout_avg_max_reward": numbers["avg_max_reward"],
        "rollout_eval_s": numbers["eval_s"],
        "kept_episodes": len(episodes),
        "kept_seeds": [e.index for e in episodes],
        "kept_lengths": lengths,
        "task": instruction,
    }
