"""Variants of a recorded LeRobotDataset (v3) that differ from it in one declared way, frames untouched.

A benchmark records its demonstrations once and derives from them, by copying the folder and
rewriting metadata (never by re-recording):

- `task`: every frame's task string replaced (one dataset per prompt, same frames);
- `state_as_environment_state`: `observation.state` also stored as `observation.environment_state`
  (values, per-episode and global statistics copied), for policies that refuse a state-only input
  (LeRobot's diffusion policy needs a camera or an environment state).

The variant is written into `<dst>.partial` and renamed to `<dst>` when complete (`files.py`).

    derive_dataset(Path("data/insertion_low"), Path("data/insertion_low_p3"), task=P3)
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from lerobot_tcfmp.files import atomic_dataset_root

STATE = "observation.state"
ENV_STATE = "observation.environment_state"


def derive_dataset(src: Path, dst: Path, *, task: str | None = None, state_as_environment_state: bool = False) -> Path:
    """Copy the dataset at `src` to `dst` with the requested changes; return `dst`.

    Raises:
        FileNotFoundError: if `src` is not a LeRobotDataset v3 folder.
        FileExistsError: if `dst` exists.
        ValueError: if `task` is given but `src` has more than one task, if `task` is empty, or if
            `state_as_environment_state` is asked of a dataset without `observation.state` or that
            already has `observation.environment_state`.
    """
    src, dst = Path(src), Path(dst)
    info_path = src / "meta" / "info.json"
    if not info_path.is_file():
        raise FileNotFoundError(f"{src} is not a LeRobotDataset v3 folder (no meta/info.json)")
    if dst.exists():
        raise FileExistsError(f"{dst} already exists: delete it or derive into another folder")
    if task is not None and not task.strip():
        raise ValueError("task must be a non-empty instruction string")
    features = json.loads(info_path.read_text())["features"]
    if state_as_environment_state and (STATE not in features or ENV_STATE in features):
        raise ValueError(
            f"state_as_environment_state needs `{STATE}` and no `{ENV_STATE}` in {src}; it has "
            f"{sorted(k for k in features if k.startswith('observation.'))}"
        )
    with atomic_dataset_root(dst) as tmp:
        shutil.copytree(src, tmp)
        if task is not None:
            _replace_task(tmp, task)
        if state_as_environment_state:
            _copy_state_to_environment_state(tmp)
    return dst


def _replace_task(root: Path, task: str) -> None:
    """One task string for every frame: meta/tasks.parquet and the episodes' `tasks` lists."""
    import pandas as pd

    tasks_path = root / "meta" / "tasks.parquet"
    tasks = pd.read_parquet(tasks_path)
    if len(tasks) != 1:
        raise ValueError(f"task replacement needs a one-task dataset, {root} has {len(tasks)} tasks")
    pd.DataFrame({"task_index": [int(tasks["task_index"].iloc[0])]}, index=pd.Index([task], name="task")).to_parquet(
        tasks_path
    )
    for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        episodes = pd.read_parquet(path)
        episodes["tasks"] = [[task] for _ in range(len(episodes))]
        episodes.to_parquet(path, index=False)


def _copy_state_to_environment_state(root: Path) -> None:
    """Add `observation.environment_state` = `observation.state`: data column, feature, statistics."""
    import pandas as pd
    import pyarrow.parquet as pq

    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["features"][ENV_STATE] = dict(info["features"][STATE])
    info_path.write_text(json.dumps(info, indent=4))

    stats_path = root / "meta" / "stats.json"
    stats = json.loads(stats_path.read_text())
    stats[ENV_STATE] = stats[STATE]
    stats_path.write_text(json.dumps(stats, indent=4))

    for path in sorted((root / "data").glob("*/*.parquet")):
        table = pq.read_table(path)
        table = table.append_column(ENV_STATE, table.column(STATE))
        metadata = dict(table.schema.metadata or {})
        if b"huggingface" in metadata:  # the datasets library's feature spec, kept in step with the columns
            hf = json.loads(metadata[b"huggingface"])
            hf_features = hf.get("info", {}).get("features", {})
            if STATE in hf_features:
                hf_features[ENV_STATE] = hf_features[STATE]
            metadata[b"huggingface"] = json.dumps(hf).encode()
        pq.write_table(table.replace_schema_metadata(metadata), path)

    prefix = f"stats/{STATE}/"
    for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        episodes = pd.read_parquet(path)
        for column in [c for c in episodes.columns if c.startswith(prefix)]:
            episodes[f"stats/{ENV_STATE}/{column[len(prefix) :]}"] = episodes[column]
        episodes.to_parquet(path, index=False)
