"""The two-goal PushT dataset: both PushT demonstration sets in one LeRobotDataset, each episode's task
the instruction that names its goal.

| episodes | source | goal | task of every frame |
|---|---|---|---|
| 0 .. n_c - 1 | `pusht_cchi_v7_replay.zarr` | centre (256, 256, pi/4) | `INSTRUCTIONS["centre"]` |
| n_c .. n_c+n_l-1 | `pusht_keypoint_x356_y356.zarr` | lower right (356, 356, pi/4) | `INSTRUCTIONS["lower_right"]` |

Each set is converted by `convert_pusht` (same features; `observation.environment_state` is the block's
gym-pusht keypoints, which do not depend on the goal) into a scratch folder, and the two are merged
with LeRobot's own `lerobot.datasets.dataset_tools.merge_datasets` (episodes re-indexed, tasks unified,
statistics aggregated over both). The merged dataset is written into `<root>.partial` and renamed when
complete, as every conversion here (`files.py`).

    tcfmp-convert-pusht --two-goal --root data/pusht_two_goal --no-images --environment-state
"""

from __future__ import annotations

import logging
import shutil
import tempfile
from pathlib import Path

from lerobot_tcfmp.data.pusht_converter import (
    ConversionArgumentError,
    check_dataset_root,
    convert_pusht,
    default_root,
)
from lerobot_tcfmp.data.pusht_source import GOAL_ZARR_NAMES, PushTZarr
from lerobot_tcfmp.envs.pusht_goal.goals import GOAL_NAMES, INSTRUCTIONS
from lerobot_tcfmp.files import atomic_dataset_root

logger = logging.getLogger(__name__)

TWO_GOAL_REPO_ID = "local/pusht_two_goal"


def goal_sources(zarr_paths: dict[str, str | Path] | None = None) -> dict[str, PushTZarr]:
    """The demonstration store of each goal, in `GOAL_NAMES` order (default: the shared copies)."""
    zarr_paths = zarr_paths or {}
    unknown = set(zarr_paths) - set(GOAL_NAMES)
    if unknown:
        raise ConversionArgumentError(f"zarr_paths keys must be among {list(GOAL_NAMES)}, got {sorted(unknown)}")
    return {goal: PushTZarr(zarr_paths.get(goal), name=GOAL_ZARR_NAMES[goal]) for goal in GOAL_NAMES}


def episodes_per_goal(sources: dict[str, PushTZarr], num_episodes: int | None) -> dict[str, int]:
    """Episodes taken from each set: the first `num_episodes` of each (default: all of each)."""
    counts = {}
    for goal, source in sources.items():
        n = source.num_episodes if num_episodes is None else num_episodes
        if not 1 <= n <= source.num_episodes:
            raise ConversionArgumentError(
                f"num_episodes (--episodes, per goal) must be in [1, {source.num_episodes}] for the {goal} set "
                f"{source.path}, got {n}"
            )
        counts[goal] = n
    return counts


def convert_two_goal_pusht(
    root: str | Path | None = None,
    *,
    repo_id: str = TWO_GOAL_REPO_ID,
    num_episodes: int | None = None,
    images: bool = True,
    environment_state: bool = False,
    zarr_paths: dict[str, str | Path] | None = None,
    image_writer_threads: int = 4,
    progress: bool = True,
) -> Path:
    """Write the two-goal PushT dataset (see the module docstring) and return its root.

    Args:
        root: Output directory; must not exist. Default `$HF_LEROBOT_HOME/<repo_id>`.
        repo_id: Dataset id of the merged dataset.
        num_episodes: Convert the first `num_episodes` episodes of EACH set (default: all, 206 + 151).
        images, environment_state, image_writer_threads, progress: as `convert_pusht`.
        zarr_paths: Optional store per goal name (default: the shared sets).

    Raises:
        FileExistsError: `root` exists.
        FileNotFoundError: A store is missing.
        ConversionArgumentError: `num_episodes` is out of range for a set.
    """
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root).expanduser().resolve() if root is not None else default_root(repo_id)
    if root.exists():
        raise FileExistsError(
            f"Output root {root} already exists; a LeRobotDataset is created into a new directory. "
            f"Delete it (rm -r {root}) or pass another --root."
        )
    sources = goal_sources(zarr_paths)
    counts = episodes_per_goal(sources, num_episodes)
    root.parent.mkdir(parents=True, exist_ok=True)
    parts_dir = Path(tempfile.mkdtemp(prefix=f".{root.name}.parts", dir=root.parent))
    try:
        parts = []
        for goal, source in sources.items():
            part_id = f"{repo_id}_{goal}"
            part_root = convert_pusht(
                parts_dir / goal,
                zarr_path=source.path,
                repo_id=part_id,
                instruction=INSTRUCTIONS[goal],
                num_episodes=counts[goal],
                images=images,
                environment_state=environment_state,
                image_writer_threads=image_writer_threads,
                progress=progress,
            )
            parts.append(LeRobotDataset(part_id, root=part_root))
        with atomic_dataset_root(root) as tmp_root:
            merge_datasets(parts, output_repo_id=repo_id, output_dir=tmp_root)
    finally:
        shutil.rmtree(parts_dir, ignore_errors=True)
    logger.info("Wrote the two-goal PushT dataset (%s) to %s", counts, root)
    return root


def check_two_goal(
    root: str | Path,
    *,
    num_episodes: int | None = None,
    images: bool = True,
    environment_state: bool = False,
    zarr_paths: dict[str, str | Path] | None = None,
) -> list[str]:
    """What is wrong with `root` as this two-goal conversion (episode lengths of both sets in order,
    features, each episode's goal instruction); an empty list if it is complete."""
    import pyarrow.parquet as pq

    sources = goal_sources(zarr_paths)
    counts = episodes_per_goal(sources, num_episodes)
    lengths = [int(x) for goal, s in sources.items() for x in s.episode_lengths[: counts[goal]]]
    expected = " then ".join(f"the first {counts[g]} of {s.path}" for g, s in sources.items())
    problems = check_dataset_root(root, lengths, expected, images=images, environment_state=environment_state)
    if problems:
        return problems
    tasks = [INSTRUCTIONS[goal] for goal in sources for _ in range(counts[goal])]
    files = sorted((Path(root).expanduser().resolve() / "meta" / "episodes").rglob("*.parquet"))
    saved = [list(t) for p in files for t in pq.read_table(p, columns=["tasks"])["tasks"].to_pylist()]
    if saved != [[t] for t in tasks]:
        problems.append(
            f"episode tasks {saved[:2]}..., expected each episode's goal instruction {list(INSTRUCTIONS.values())}"
        )
    return problems
