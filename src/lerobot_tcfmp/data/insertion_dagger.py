"""Expert-labelled policy rollouts of the bimanual insertion task: one round of DAgger (Ross et al., 2011).

Behaviour cloning on the expert's demonstrations only shows the policy the states the expert visits. Once
the policy drifts (a yaw misalignment, the adapter resting beside the pegs), it is in states no
demonstration covers. DAgger rolls the trained policy out and asks the expert, at every state the policy
visited, what it would have done; training on the demonstrations plus those labels teaches the recovery.
The scripted expert (`InsertionExpert`) reads the simulator, so it can label any state, including ones it
would never reach itself. Its integral term runs along the policy's trajectory, as it would if it had
taken over there.

The rollout goes through LeRobot's eval code (`checkpoint_eval.evaluate_in_env`), the policy's actions
drive the env, and each frame stores the observation the policy saw with the expert's action for the same
state (not the policy's). Every episode is kept, successful or not (the failures are what DAgger is for).
The frames are written with the demonstrations' features (`insertion_demos.dataset_features`) and merged
after them with LeRobot's `merge_datasets`.

    python experiments/insertion_dagger.py --checkpoint outputs/.../pretrained_model --noise low --episodes 100
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from lerobot_tcfmp.data.merge import merge_new_episodes, single_task
from lerobot_tcfmp.files import atomic_dataset_root
from lerobot_tcfmp.rollout.recorder import SeededEpisodeRecorder, record_rollouts

logger = logging.getLogger(__name__)


class ExpertLabelRecorder(SeededEpisodeRecorder):
    """Records, for each seeded episode, the `agent_pos` the policy saw before every step and the scripted
    expert's action for the state of that step, plus whether the episode succeeded."""

    def __init__(self, env):
        from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

        super().__init__(env)
        self.expert = InsertionExpert()

    def start_episode(self, rec: dict, obs, info: dict) -> None:
        self.expert.reset()
        rec.update(states=[], labels=[], success=False, failure=None, _obs=np.array(obs["agent_pos"]))

    def step(self, action):
        rec = self._current
        if rec is not None and not rec["done"]:  # label the state before the policy's action moves it
            rec["states"].append(rec["_obs"])
            env = self.env.unwrapped
            rec["labels"].append(env.clip_action(self.expert.act(env)))  # as the demonstrations store actions
        return super().step(action)

    def record_step(self, rec: dict, action, obs, reward: float, info: dict) -> None:
        rec["_obs"] = np.array(obs["agent_pos"])
        rec["success"] = rec["success"] or bool(info.get("is_success", False))
        rec["failure"] = rec["failure"] or info.get("failure_reason")


def collect_labelled_episodes(
    pretrained_dir: str | Path,
    *,
    noise: str,
    instruction: str,
    n_episodes: int,
    start_seed: int,
    max_steps: int,
    batch_size: int = 10,
    device: str = "cpu",
) -> tuple[list[dict], dict]:
    """Roll the policy in `pretrained_dir` out for `n_episodes` episodes (seeds `start_seed`, ...) of
    `--env.type=bimanual_insertion --env.noise=<noise> --env.obs_type=state`; return the expert-labelled
    episodes in seed order ({"seed", "states", "labels", "success", "failure"}) and LeRobot's numbers."""
    from lerobot_tcfmp.envs.configs import BimanualInsertionEnvConfig

    env_cfg = BimanualInsertionEnvConfig(
        noise=noise, obs_type="state", instruction=instruction, episode_length=max_steps
    )
    records, numbers = record_rollouts(
        pretrained_dir,
        env_cfg,
        ExpertLabelRecorder,
        n_episodes=n_episodes,
        start_seed=start_seed,
        batch_size=batch_size,
        device=device,
    )
    episodes = [{k: rec[k] for k in ("seed", "states", "labels", "success", "failure")} for rec in records]
    return episodes, numbers


def write_labelled_dataset(
    root: str | Path, episodes: list[dict], *, task: str, repo_id: str = "local/insertion_dagger"
) -> Path:
    """Write the expert-labelled `episodes` as an insertion LeRobotDataset (state only, the demonstrations'
    features, every frame's task `task`) into the new directory `root`."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_tcfmp.data.insertion_demos import dataset_features, write_episode
    from lerobot_tcfmp.envs.bimanual_insertion.constants import FPS

    episodes = [e for e in episodes if e["states"]]
    if not episodes:
        raise ValueError("no labelled frames to write: every rollout ended before its first step")
    root = Path(root).expanduser().resolve()
    if root.exists():
        raise FileExistsError(f"Output root {root} already exists; delete it or pass another root.")
    with atomic_dataset_root(root) as tmp_root:
        dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=FPS,
            features=dataset_features((), 0, 0, False),
            root=tmp_root,
            robot_type="floating_grippers",
            use_videos=False,
            image_writer_threads=0,
        )
        try:
            for i, e in enumerate(episodes):
                frames = [
                    {"state": s, "action": a, "images": {}} for s, a in zip(e["states"], e["labels"], strict=True)
                ]
                write_episode(dataset, frames, task, (), i, e["seed"])
        finally:
            dataset.finalize()
    return root


def build_dagger_dataset(
    pretrained_dir: str | Path,
    demos_root: str | Path,
    root: str | Path,
    *,
    noise: str,
    n_episodes: int,
    start_seed: int,
    max_steps: int,
    batch_size: int = 10,
    device: str = "cpu",
) -> dict:
    """Collect expert-labelled rollouts of the policy and merge them after the demonstrations in `demos_root`
    into `root`, every labelled frame with the demonstrations' (single) task; returns a summary."""
    task = single_task(demos_root, "DAgger here")
    episodes, numbers = collect_labelled_episodes(
        pretrained_dir,
        noise=noise,
        instruction=task,
        n_episodes=n_episodes,
        start_seed=start_seed,
        max_steps=max_steps,
        batch_size=batch_size,
        device=device,
    )
    root = merge_new_episodes(
        demos_root,
        root,
        lambda scratch: write_labelled_dataset(scratch, episodes, task=task),
        repo_id=f"local/{Path(root).name}",
        feature_hint="record the demonstrations state-only (`tcfmp-generate-insertion` without --images)",
    )
    frames = [len(e["states"]) for e in episodes]
    logger.info("Labelled %d frames of %d rollouts (%.0f %% success) -> %s", sum(frames), n_episodes,
                numbers["pc_success"], root)  # fmt: skip
    return {
        "rollout_episodes": n_episodes,
        "rollout_start_seed": start_seed,
        "rollout_max_steps": max_steps,
        "rollout_pc_success": numbers["pc_success"],
        "rollout_eval_s": numbers["eval_s"],
        "labelled_frames": sum(frames),
        "labelled_lengths": frames,
        "failures": sorted({e["failure"] for e in episodes if e["failure"]}),
        "task": task,
    }
