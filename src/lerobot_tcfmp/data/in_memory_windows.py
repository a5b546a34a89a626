"""Training windows from a LeRobotDataset held in memory, for fast CPU training.

LeRobot's `LeRobotDataset.__getitem__` answers each sample with several Arrow queries (about 3-7 ms a
sample here, measured on the PushT state dataset), so at batch 64 on 2 cores data loading, not the
network, bounds lerobot-train. This module reads the columns once through LeRobot's own loader and
then cuts windows by tensor indexing with LeRobot's semantics: for a frame i of episode [s, e) and a
delta d, the frame is clamp(i + d, s, e - 1) and `<key>_is_pad` marks i + d outside [s, e); `timestamp` is
frame i's; the last `drop_n_last_frames` frames of each episode are never a window start (as
`EpisodeAwareSampler`).
"""

import logging

import numpy as np
import torch
from torch import Tensor

from lerobot.datasets.lerobot_dataset import LeRobotDataset


def _column(dataset: LeRobotDataset, key: str) -> Tensor:
    """A whole numeric column as a (N, ...) tensor; images as uint8 (N, C, H, W)."""
    feature = dataset.meta.features[key]
    if feature["dtype"] in ("image", "video"):
        images = []
        for start in range(0, len(dataset.hf_dataset), 1024):
            rows = dataset.hf_dataset[start : start + 1024][key]  # float (C, H, W) in [0, 1]
            images.append((torch.stack(rows) * 255).round().to(torch.uint8))
        return torch.cat(images)
    column = dataset.hf_dataset.data.column(key).combine_chunks()
    # fixed-size list columns (vectors) flatten to their values; scalar columns are already flat
    values = column.flatten().to_numpy(zero_copy_only=False) if hasattr(column, "flatten") else column.to_numpy()
    return torch.from_numpy(np.array(values).reshape(len(column), *feature["shape"]))  # copy: writable


class InMemoryWindows:
    """Random training batches of LeRobot-style windows, drawn epoch by epoch without replacement.

    Args:
        dataset: a LeRobotDataset created with `delta_timestamps` (e.g. by LeRobot's `make_dataset`).
        drop_n_last_frames: frames at each episode's end that never start a window.
        seed: seed of the shuffling generator.
    """

    def __init__(self, dataset: LeRobotDataset, drop_n_last_frames: int = 0, seed: int = 0):
        delta_indices = dataset.reader.delta_indices  # set from the policy's delta timestamps
        if delta_indices is None:
            raise ValueError("The dataset has no delta_timestamps: create it with the policy's delta indices.")
        if any(ft["dtype"] == "video" for ft in dataset.meta.features.values()):
            raise ValueError("Video features are not supported in memory: convert with image features instead.")
        self.delta_indices = {k: torch.tensor(v) for k, v in delta_indices.items()}
        self.camera_keys = list(dataset.meta.camera_keys)
        keys = [k for k, ft in dataset.meta.features.items() if ft["dtype"] not in ("string",)]
        keys = [k for k in keys if k.startswith("observation.") or k == "action"]
        self.columns = {k: _column(dataset, k) for k in keys}
        # each frame's time since its episode's start (LeRobot's `timestamp`; the episode clock reads it)
        self.timestamp = torch.as_tensor(np.asarray(dataset.hf_dataset.data.column("timestamp").to_numpy()))

        episode = torch.as_tensor(np.asarray(dataset.hf_dataset.data.column("episode_index").to_numpy()))
        n = len(episode)
        change = torch.ones(n, dtype=torch.bool)
        change[1:] = episode[1:] != episode[:-1]
        run_id = torch.cumsum(change.long(), 0) - 1  # contiguous runs = episodes
        starts = torch.nonzero(change).squeeze(1)
        ends = torch.cat([starts[1:], torch.tensor([n])])
        self.ep_start, self.ep_end = starts[run_id], ends[run_id]  # (N,), (N,)
        self.episode_index = episode
        positions = torch.arange(n)
        self.valid_starts = positions[positions < self.ep_end - drop_n_last_frames]

        task_index = torch.as_tensor(np.asarray(dataset.hf_dataset.data.column("task_index").to_numpy()))
        tasks = dataset.meta.tasks  # DataFrame: index = task string, column task_index
        by_index = {int(i): str(t) for t, i in zip(tasks.index, tasks["task_index"], strict=True)}
        self.task_strings = [by_index[i] for i in sorted(by_index)]
        self.task_index = task_index
        self.generator = torch.Generator().manual_seed(seed)
        self._order = torch.empty(0, dtype=torch.long)
        logging.info("In-memory windows: %d frames, %d window starts, keys %s", n, len(self.valid_starts), sorted(keys))

    def __len__(self) -> int:
        return len(self.valid_starts)

    def _next_indices(self, batch_size: int) -> Tensor:
        while len(self._order) < batch_size:  # refill with a fresh epoch permutation
            perm = self.valid_starts[torch.randperm(len(self.valid_starts), generator=self.generator)]
            self._order = torch.cat([self._order, perm])
        idx, self._order = self._order[:batch_size], self._order[batch_size:]
        return idx

    def skip(self, n_batches: int, batch_size: int) -> None:
        """Advance the sampler past `n_batches` batches without building them: a resumed run then draws the
        windows the uninterrupted run would have drawn next."""
        for _ in range(n_batches):
            self._next_indices(batch_size)

    def batch(self, indices: Tensor) -> dict:
        """The LeRobot training batch of the windows starting at `indices` (B,)."""
        out: dict = {}
        s, e = self.ep_start[indices, None], self.ep_end[indices, None]  # (B, 1)
        for key, column in self.columns.items():
            deltas = self.delta_indices.get(key)
            if deltas is None:
                out[key] = column[indices]
                continue
            query = indices[:, None] + deltas[None, :]  # (B, D)
            out[f"{key}_is_pad"] = (query < s) | (query >= e)
            out[key] = column[torch.minimum(torch.maximum(query, s), e - 1)]  # (B, D, ...)
        for key in self.camera_keys:
            out[key] = out[key].to(torch.float32) / 255.0
        out["timestamp"] = self.timestamp[indices]  # (B,) of the window's current frame
        out["task"] = [self.task_strings[i] for i in self.task_index[indices].tolist()]
        return out

    def sample(self, batch_size: int, return_indices: bool = False) -> dict | tuple[dict, Tensor]:
        """The next random batch; with `return_indices`, also the (B,) window start positions."""
        indices = self._next_indices(batch_size)
        return (self.batch(indices), indices) if return_indices else self.batch(indices)

    def describe(self, indices: Tensor) -> list[str]:
        """'episode E frame F' of each window start, for error messages."""
        frames = (indices - self.ep_start[indices]).tolist()
        return [f"episode {e} frame {f}" for e, f in zip(self.episode_index[indices].tolist(), frames, strict=True)]

    def evenly_spaced_starts(self, count: int) -> Tensor:
        """`count` window starts spread evenly over the data (all of them if count <= 0 or too large)."""
        if count <= 0 or count >= len(self.valid_starts):
            return self.valid_starts
        picks = torch.linspace(0, len(self.valid_starts) - 1, count).round().long()
        return self.valid_starts[picks]
