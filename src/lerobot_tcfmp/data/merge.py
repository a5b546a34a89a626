"""Two LeRobotDatasets joined into one with LeRobot's own `merge_datasets`, written atomically: demonstrations
followed by extra episodes (a policy's rollouts, expert-labelled states)."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from lerobot_tcfmp.files import atomic_dataset_root


def merge_two_datasets(first_root: str | Path, second_root: str | Path, root: str | Path, *, repo_id: str,
                       feature_hint: str) -> Path:  # fmt: skip
    """The episodes of `first_root` followed by those of `second_root`, merged into the new directory `root`.

    Raises:
        FileExistsError: if `root` exists.
        ValueError: if the two datasets have other features (`feature_hint` says how to make them match).
    """
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root).expanduser().resolve()
    if root.exists():
        raise FileExistsError(f"Output root {root} already exists; delete it or pass another root.")
    parts = [
        LeRobotDataset("local/first", root=Path(first_root).resolve()),
        LeRobotDataset("local/second", root=Path(second_root).resolve()),
    ]
    features = [set(p.meta.features) for p in parts]
    if features[0] != features[1]:
        raise ValueError(
            f"{first_root} has the features {sorted(features[0])} and {second_root} {sorted(features[1])}: "
            f"{feature_hint}"
        )
    with atomic_dataset_root(root) as tmp_root:
        merge_datasets(parts, output_repo_id=repo_id, output_dir=tmp_root)
    return root


def merge_new_episodes(
    first_root: str | Path,
    root: str | Path,
    write_episodes: Callable[[Path], Path],
    *,
    repo_id: str,
    feature_hint: str,
) -> Path:
    """`write_episodes(scratch_root)` writes the new episodes as a dataset in a scratch folder beside `root`;
    they are merged after `first_root` into the new directory `root` and the scratch folder is removed."""
    root = Path(root).expanduser().resolve()
    root.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{root.name}.new", dir=root.parent))
    try:
        second = write_episodes(scratch / "episodes")
        return merge_two_datasets(first_root, second, root, repo_id=repo_id, feature_hint=feature_hint)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def single_task(root: str | Path, purpose: str) -> str:
    """The one task string of the dataset in `root`; `purpose` names what needs exactly one.

    Raises:
        ValueError: if the dataset holds several tasks.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    tasks = list(LeRobotDatasetMetadata("local/dataset", root=Path(root).resolve()).tasks.index)
    if len(tasks) != 1:
        raise ValueError(f"{root} holds {len(tasks)} tasks {tasks}; {purpose} expects one")
    return tasks[0]
