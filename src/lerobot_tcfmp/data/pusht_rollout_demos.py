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
import shutil
import tempfile
from pathlib import Path

import numpy as np

from lerobot_tcfmp.benchmarking.episode_recorder import SeededEpisodeRecorder, make_recording_vector_env
from lerobot_tcfmp.data.atomic import atomic_dataset_root
from lerobot_tcfmp.data.pusht_converter import PUSHT_FPS, pusht_features, write_episode
from lerobot_tcfmp.data.pusht_source import PushTEpisode

logger = logging.getLogger(__name__)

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
    from lerobot_tcfmp.benchmarking.checkpoint_eval import evaluate_in_env
    from lerobot_tcfmp.compat import pusht_env_config

    recorders: list[PushTTrajectoryRecorder] = []
    numbers = evaluate_in_env(
        pretrained_dir,
        pusht_env_config(ROLLOUT_OBS_TYPE, episode_length=max_steps),
        n_episodes=n_episodes,
        batch_size=batch_size,
        start_seed=start_seed,
        device=device,
        make_envs=lambda cfg, n_envs: make_recording_vector_env(
            cfg, n_envs, wrap=PushTTrajectoryRecorder, recorders=recorders
        ),
    )
    recorded = {seed: rec for r in recorders for seed, rec in r.episodes.items()}
    episodes = []
    for seed, success in zip(numbers["seeds"], numbers["successes"], strict=True):
        rec = recorded[seed]
        if rec["success"] != bool(success):
            raise RuntimeError(f"seed {seed}: the recorded success {rec['success']} disagrees with LeRobot's {success}")
        if success:
            episodes.append(to_episode(rec))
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
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root).expanduser().resolve()
    if root.exists():
        raise FileExistsError(f"Output root {root} already exists; delete it or pass another root.")
    parts = [
        LeRobotDataset("local/pusht_demos", root=Path(demos_root).resolve()),
        LeRobotDataset("local/pusht_rollouts", root=Path(rollouts_root).resolve()),
    ]
    features = [set(p.meta.features) for p in parts]
    if features[0] != features[1]:
        raise ValueError(
            f"the demonstrations ({sorted(features[0])}) and the rollouts ({sorted(features[1])}) have other "
            "features: convert the demonstrations with `tcfmp-convert-pusht --no-images --environment-state`"
        )
    with atomic_dataset_root(root) as tmp_root:
        merge_datasets(parts, output_repo_id=repo_id, output_dir=tmp_root)
    return root


def demonstrations_task(demos_root: str | Path) -> str:
    """The one task string of the demonstrations in `demos_root`."""
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    tasks = list(LeRobotDatasetMetadata("local/pusht_demos", root=Path(demos_root).resolve()).tasks.index)
    if len(tasks) != 1:
        raise ValueError(f"{demos_root} holds {len(tasks)} tasks {tasks}; filtered BC here expects one")
    return tasks[0]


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
    root = Path(root).expanduser().resolve()
    root.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{root.name}.rollouts", dir=root.parent))
    try:
        rollouts = write_rollout_dataset(scratch / "rollouts", episodes, instruction=instruction)
        merge_with_demonstrations(demos_root, rollouts, root)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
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
