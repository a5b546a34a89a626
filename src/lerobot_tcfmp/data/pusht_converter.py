"""Convert the PushT zarr demonstrations into a local LeRobotDataset v3 with an instruction per frame.

Features written (fps 10, images stored as PNG `image` features, no video codec):

| key | shape | dtype | from |
|---|---|---|---|
| `observation.image` | (96, 96, 3) | image (uint8) | `data/img` (omitted with `--no-images`) |
| `observation.state` | (2,) | float32 | `data/state[:, :2]`, agent x, y |
| `observation.environment_state` | (16,) | float32 | gym-pusht keypoints of `data/state` |
| `action` | (2,) | float32 | `data/action`, absolute target agent position |

`observation.environment_state` is written with `--environment-state`. Every frame's task is the
instruction (default: the `lerobot/pusht` task string). The result
trains through `lerobot-train --dataset.repo_id=<repo id> --dataset.root=<root>` unchanged.

`--goal lower_right` converts the set recorded with that goal (`pusht_keypoint_x356_y356.zarr`) with the
instruction that names it (`envs/pusht_goal/goals.py`); `--goal centre` the standard set likewise.
`--two-goal` converts both and merges them into one dataset (`data/pusht_two_goal.py`; `--episodes N`
then takes the first N of each set).

The dataset is written into `<root>.partial` and renamed to `<root>` when complete, so an interrupted
conversion (Ctrl-C, SIGTERM, an error) leaves no `<root>` (`files.py`). Source frames with
NaN/inf are refused before anything is written, naming the episode and frame. `--verify` checks an
existing root against the source (episode count, frames per episode, features, readable files) and
exits 1 if it is incomplete or from other settings.

The command line is `tcfmp-convert-pusht` (`scripts/convert_pusht.py`).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_tcfmp.data.finite import check_finite_frames
from lerobot_tcfmp.data.pusht_keypoints import ENV_STATE_DIM, NUM_KEYPOINTS, keypoints_from_state
from lerobot_tcfmp.data.pusht_source import (
    PushTZarr,
)
from lerobot_tcfmp.files import atomic_dataset_root

logger = logging.getLogger(__name__)

# The task string of the hub dataset `lerobot/pusht`, converted from the same demonstrations.
DEFAULT_INSTRUCTION = "Push the T-shaped block onto the T-shaped target."
DEFAULT_REPO_ID = "local/pusht"
PUSHT_FPS = 10


class ConversionArgumentError(ValueError):
    """An argument of `convert_pusht` is out of range (reported as a usage error by the CLI)."""


def pusht_features(
    *, images: bool = True, environment_state: bool = False, image_shape: tuple[int, int, int] = (96, 96, 3)
) -> dict[str, dict]:
    """LeRobotDataset feature spec of a converted PushT dataset (see the module docstring)."""
    features: dict[str, dict] = {}
    if images:
        features[OBS_IMAGE] = {
            "dtype": "image",
            "shape": tuple(image_shape),
            "names": ["height", "width", "channel"],
        }
    features[OBS_STATE] = {"dtype": "float32", "shape": (2,), "names": ["agent_x", "agent_y"]}
    if environment_state:
        features[OBS_ENV_STATE] = {
            "dtype": "float32",
            "shape": (ENV_STATE_DIM,),
            "names": [f"keypoint_{i}_{axis}" for i in range(NUM_KEYPOINTS) for axis in ("x", "y")],
        }
    features[ACTION] = {"dtype": "float32", "shape": (2,), "names": ["target_x", "target_y"]}
    return features


def default_root(repo_id: str) -> Path:
    """Where LeRobot looks for `repo_id` when no root is given: `$HF_LEROBOT_HOME/<repo_id>`."""
    from lerobot.utils.constants import HF_LEROBOT_HOME

    return HF_LEROBOT_HOME / repo_id


def convert_pusht(
    root: str | Path | None = None,
    *,
    zarr_path: str | Path | None = None,
    repo_id: str = DEFAULT_REPO_ID,
    instruction: str = DEFAULT_INSTRUCTION,
    num_episodes: int | None = None,
    images: bool = True,
    environment_state: bool = False,
    image_writer_threads: int = 4,
    progress: bool = True,
) -> Path:
    """Write a PushT zarr store as a LeRobotDataset v3 and return its root.

    Args:
        root: Output directory; must not exist. Default `$HF_LEROBOT_HOME/<repo_id>`.
        zarr_path: Input store. Default: the shared standard set (`pusht_source.resolve_pusht_zarr`).
        repo_id: Dataset id written into the metadata (`--dataset.repo_id` when training).
        instruction: Task string of every frame.
        num_episodes: Convert only the first `num_episodes` episodes (default: all).
        images: Write `observation.image`.
        environment_state: Write `observation.environment_state` (gym-pusht keypoints).
        image_writer_threads: Threads writing PNG frames (only with images).
        progress: Show a tqdm bar over episodes.

    Raises:
        FileExistsError: `root` exists.
        FileNotFoundError: The zarr store is missing.
        ConversionArgumentError: `num_episodes` or `instruction` is out of range.
        ValueError: A source frame holds NaN/inf (nothing is written).
    """
    from tqdm import tqdm

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root).expanduser().resolve() if root is not None else default_root(repo_id)
    if root.exists():
        raise FileExistsError(
            f"Output root {root} already exists; a LeRobotDataset is created into a new directory. "
            f"Delete it (rm -r {root}) or pass another --root."
        )
    if not instruction.strip():
        raise ConversionArgumentError(f"instruction (--instruction) must be a non-empty string, got {instruction!r}")
    source = PushTZarr(zarr_path)
    if num_episodes is None:
        num_episodes = source.num_episodes
    if not 1 <= num_episodes <= source.num_episodes:
        raise ConversionArgumentError(
            f"num_episodes (--episodes) must be in [1, {source.num_episodes}] for {source.path}, got {num_episodes}"
        )

    for index in range(num_episodes):  # refuse NaN/inf before anything is written
        start, end = source.episode_bounds(index)
        arrays = {"data/state": source.state[start:end], "data/action": source.action[start:end]}
        check_finite_frames(arrays, index, str(source.path))
    features = pusht_features(images=images, environment_state=environment_state, image_shape=source.image_shape)
    logger.info(
        "Converting %d of %d episodes of %s to %s (repo_id %s, features %s, task %r)",
        num_episodes,
        source.num_episodes,
        source.path,
        root,
        repo_id,
        list(features),
        instruction,
    )
    start_time = time.perf_counter()
    with atomic_dataset_root(root) as tmp_root:
        dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=PUSHT_FPS,
            features=features,
            root=tmp_root,
            robot_type="pusht",
            use_videos=False,
            image_writer_threads=image_writer_threads if images else 0,
        )
        try:
            for index in tqdm(range(num_episodes), desc="episodes", unit="ep", disable=not progress):
                write_episode(dataset, source.episode(index, images=images), instruction, environment_state)
        finally:
            dataset.finalize()  # closes the writers; on an error the partial root is deleted after it
    logger.info(
        "Wrote %d episodes, %d frames to %s in %.1f s",
        dataset.meta.total_episodes,
        dataset.meta.total_frames,
        root,
        time.perf_counter() - start_time,
    )
    return root


def write_episode(dataset, episode, instruction: str, environment_state: bool) -> None:
    """Add one `PushTEpisode` (state, action, optional frames) to `dataset` as an episode whose every frame has
    the task `instruction`; the block keypoints come from its states (`pusht_keypoints`)."""
    env_state = keypoints_from_state(episode.state) if environment_state else None  # (T, 16)
    for t in range(len(episode)):
        frame = {OBS_STATE: episode.state[t, :2], ACTION: episode.action[t], "task": instruction}
        if episode.image is not None:
            frame[OBS_IMAGE] = episode.image[t]
        if env_state is not None:
            frame[OBS_ENV_STATE] = env_state[t]
        dataset.add_frame(frame)
    dataset.save_episode()


def check_converted(
    root: str | Path,
    *,
    zarr_path: str | Path | None = None,
    num_episodes: int | None = None,
    images: bool = True,
    environment_state: bool = False,
) -> list[str]:
    """What is wrong with the dataset at `root` as a conversion of `num_episodes` (default all) source
    episodes with these features; an empty list if it is complete. Reads metadata and parquet footers only."""
    source = PushTZarr(zarr_path)
    n = source.num_episodes if num_episodes is None else num_episodes
    return check_dataset_root(
        root,
        source.episode_lengths[:n].tolist(),
        f"the first {n} of {source.path}",
        images=images,
        environment_state=environment_state,
    )


def check_dataset_root(
    root: str | Path, lengths: list[int], expected: str, *, images: bool, environment_state: bool
) -> list[str]:
    """What is wrong with the dataset at `root` as one holding episodes of `lengths` frames (described by
    `expected` in the messages) with these features; an empty list if nothing is."""
    import pyarrow.parquet as pq

    root = Path(root).expanduser().resolve()
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        return [f"{info_path} does not exist"]
    n = len(lengths)
    try:
        info = json.loads(info_path.read_text())
        written = {k for k in info["features"] if k == ACTION or k.startswith("observation.")}
        data_rows = sum(pq.read_metadata(p).num_rows for p in sorted((root / "data").rglob("*.parquet")))
        episode_files = sorted((root / "meta" / "episodes").rglob("*.parquet"))
        saved_lengths = [int(x) for p in episode_files for x in pq.read_table(p, columns=["length"])["length"]]
    except Exception as e:  # a truncated JSON or parquet file (no footer) is an incomplete dataset
        return [f"{root} is unreadable: {type(e).__name__}: {e}"]
    problems = []
    if info.get("total_episodes") != n or saved_lengths != lengths:
        problems.append(
            f"{info.get('total_episodes')} episodes with {len(saved_lengths)} episode records, expected {expected}"
        )
    elif info.get("total_frames") != sum(lengths) or data_rows != sum(lengths):
        problems.append(
            f"{info.get('total_frames')} frames in meta/info.json and {data_rows} in data/, expected {sum(lengths)}"
        )
    features = set(pusht_features(images=images, environment_state=environment_state))
    if written != features:
        problems.append(f"features {sorted(written)}, expected {sorted(features)} for these flags")
    return problems
