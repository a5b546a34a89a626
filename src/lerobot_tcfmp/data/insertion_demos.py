"""Record scripted demonstrations of the bimanual insertion task as a LeRobotDataset v3.

Each episode starts from a seeded random start pose (seed = --seed + attempt). The env adds
the chosen level of action and observation noise; the dataset stores the noisy observation
and the expert's intended (clean) action within the robot's per-step limits (`clip_action`),
so demonstrations contain recoveries from the perturbations. Only successful episodes are
kept; the command reports how many were discarded. The dataset is written into
`<root>.partial` and renamed to `<root>` when complete (with `--overwrite` the old root is
deleted only then), so an interrupted run (Ctrl-C, SIGTERM, an error) leaves no `<root>`; an
episode with a NaN/inf state or action is refused with its
attempt, seed and frame named. The command line is `tcfmp-generate-insertion` (`scripts/generate_insertion.py`):

    tcfmp-generate-insertion --root data/insertion_low --repo-id local/insertion_low --noise low
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from lerobot_tcfmp.data.finite import check_finite_frames
from lerobot_tcfmp.envs.bimanual_insertion.constants import (
    ACTION_DIM,
    ARMS,
    CAMERAS,
    EPISODE_LENGTH,
    FPS,
    IMAGE_SIZE,
    STATE_DIM,
)
from lerobot_tcfmp.envs.bimanual_insertion.prompts import resolve_instruction
from lerobot_tcfmp.files import atomic_dataset_root

# Version of what a recorded dataset holds; consumers that cache recordings re-record on a mismatch.
# 1: the expert's raw action. 2: the action within the env's per-step limits (`clip_action`). The raw expert
# asks for up to 0.24 m per step in the carry (31 % of the noise-low frames above the 3 cm the robot
# executes), which stretched the action normalisation 4-fold in x (-8..234 mm instead of -30..30 mm) and
# left the insertion's ~3 mm steps a sliver of its range.
DEMO_FORMAT = 2

ARM_STATE_NAMES = [
    *(f"rot6d_{i}" for i in range(6)),
    "dpos_x", "dpos_y", "dpos_z",
    "peg_cbrt_x", "peg_cbrt_y", "peg_cbrt_z",
    "force_x", "force_y", "force_z",
    "torque_x", "torque_y", "torque_z",
]  # fmt: skip
ARM_ACTION_NAMES = [*(f"drot6d_{i}" for i in range(6)), "dx", "dy", "dz"]


def dataset_features(cameras: tuple[str, ...], height: int, width: int, use_videos: bool) -> dict:
    """LeRobot feature spec: 36-D state, 18-D action and one image (or video) per camera."""
    features = {
        "observation.state": {
            "dtype": "float32",
            "shape": (STATE_DIM,),
            "names": [f"{arm}_{n}" for arm in ARMS for n in ARM_STATE_NAMES],
        },
        "action": {
            "dtype": "float32",
            "shape": (ACTION_DIM,),
            "names": [f"{arm}_{n}" for arm in ARMS for n in ARM_ACTION_NAMES],
        },
    }
    for cam in cameras:
        features[f"observation.images.{cam}"] = {
            "dtype": "video" if use_videos else "image",
            "shape": (height, width, 3),
            "names": ["height", "width", "channels"],
        }
    return features


def rollout(env, expert, seed: int, max_steps: int) -> tuple[list[dict], bool, str | None]:
    """One expert episode: frames {"state", "action", "images"}, success, failure reason."""
    obs, _ = env.reset(seed=seed)
    expert.reset()
    frames = []
    info: dict = {}
    for _ in range(max_steps):
        action = env.clip_action(expert.act(env))  # what the robot executes; stored and stepped alike
        frames.append({"state": obs["agent_pos"], "action": action, "images": obs.get("pixels", {})})
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return frames, bool(info.get("is_success", False)), info.get("failure_reason")


def generate(
    root: Path,
    repo_id: str,
    episodes: int = 200,
    noise: str = "none",
    images: bool = False,
    cameras: tuple[str, ...] = CAMERAS,
    image_size: int = IMAGE_SIZE,
    use_videos: bool = False,
    instruction: str = "P1",
    seed: int = 0,
    max_steps: int = EPISODE_LENGTH,
    max_attempts: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> dict:
    """Record `episodes` successful expert episodes; returns counts and timing.

    Raises:
        FileExistsError: if `root` exists and `overwrite` is False.
        RuntimeError: if `max_attempts` (default 2 x episodes) run out first.
        ValueError: if a kept episode has a NaN/inf state or action.
    On any error `root` is left as it was (`files.py`).
    """
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import datasets
    from tqdm import tqdm

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    datasets.disable_progress_bars()  # one "Map" bar per saved episode otherwise

    from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
    from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

    root = Path(root)
    if root.exists() and not overwrite:
        raise FileExistsError(f"--root {root} already exists (pass --overwrite to replace it)")
    task = resolve_instruction(instruction)
    cams = tuple(cameras) if images else ()
    env = BimanualInsertionEnv(
        obs_type="pixels_agent_pos" if images else "state",
        cameras=cams if images else (),
        observation_width=image_size,
        observation_height=image_size,
        noise=noise,
        instruction=task,
    )
    expert = InsertionExpert()
    max_attempts = 2 * episodes if max_attempts is None else max_attempts
    kept, discarded, attempts, failures = 0, 0, 0, {}
    t0 = time.perf_counter()
    bar = tqdm(total=episodes, desc=f"insertion demos ({noise})", unit="ep", disable=not progress)
    with atomic_dataset_root(root, replace=overwrite) as tmp_root:
        dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=FPS,
            features=dataset_features(cams, image_size, image_size, use_videos),
            root=tmp_root,
            robot_type="floating_grippers",
            use_videos=use_videos,
            image_writer_threads=4 if images else 0,
        )
        try:
            while kept < episodes:
                if attempts >= max_attempts:
                    raise RuntimeError(
                        f"only {kept} of {episodes} episodes succeeded in {attempts} attempts; raise --max-attempts"
                    )
                frames, success, reason = rollout(env, expert, seed + attempts, max_steps)
                attempts += 1
                if not success:
                    discarded += 1
                    key = reason.split(" during")[0] if reason else "not seated in time"
                    failures[key] = failures.get(key, 0) + 1
                    bar.set_postfix(discarded=discarded)
                    continue
                write_episode(dataset, frames, task, cams, kept, seed + attempts - 1)
                kept += 1
                bar.update(1)
        finally:
            bar.close()
            dataset.finalize()
            env.close()
    elapsed = time.perf_counter() - t0
    summary = {
        "format": DEMO_FORMAT,
        "kept": kept,
        "discarded": discarded,
        "attempts": attempts,
        "failures": failures,
        "frames": dataset.meta.total_frames,
        "seconds": elapsed,
        "root": str(root),
    }
    return summary


def write_episode(dataset, frames: list[dict], task: str, cams: tuple[str, ...], episode: int, seed: int) -> None:
    """Add one recorded episode, after refusing NaN/inf states and actions."""
    arrays = {
        "observation.state": np.stack([fr["state"] for fr in frames]),
        "action": np.stack([fr["action"] for fr in frames]),
    }
    check_finite_frames(arrays, episode, f"insertion rollout (seed {seed})")
    for fr in frames:
        frame = {"observation.state": fr["state"], "action": fr["action"], "task": task}
        for cam in cams:
            frame[f"observation.images.{cam}"] = fr["images"][cam]
        dataset.add_frame(frame)
    dataset.save_episode()
