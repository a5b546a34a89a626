"""Where the shared PushT demonstrations live, and a reader for their zarr stores.

The machines of this project cannot reach the Hugging Face hub, so tests, benchmarks and the
converter read offline copies of the Diffusion Policy PushT demonstrations from
`<repo root>/../shared/data/pusht/` (see the README there). The folder can be moved with the
environment variable `TCFMP_PUSHT_DIR`.

Zarr layout (both stores): `data/img` (N, 96, 96, 3) RGB (float32 holding integers 0..255 in
the standard set, uint8 in the moved-goal set), `data/state` (N, 5) = agent x, agent y,
block x, block y, block angle, `data/action` (N, 2) absolute target agent position,
`meta/episode_ends` (E,) exclusive end index of each episode.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PUSHT_DIR_ENV_VAR = "TCFMP_PUSHT_DIR"
# Goal T at gym-pusht's (256, 256, pi/4): 206 episodes, 25,650 frames.
STANDARD_ZARR_NAME = "pusht_cchi_v7_replay.zarr"
# Goal T moved to (356, 356, pi/4): 151 episodes, 24,644 frames.
MOVED_GOAL_ZARR_NAME = "pusht_keypoint_x356_y356.zarr"
# The store recorded with each named goal of the two-goal PushT (`envs/pusht_goal/goals.py`).
GOAL_ZARR_NAMES = {"centre": STANDARD_ZARR_NAME, "lower_right": MOVED_GOAL_ZARR_NAME}

_REQUIRED_ARRAYS = ("data/img", "data/state", "data/action", "meta/episode_ends")


def repo_root() -> Path:
    """The project checkout this module sits in (`src/lerobot_tcfmp/data/` is three levels down)."""
    return Path(__file__).resolve().parents[3]


def pusht_data_dir() -> Path:
    """The folder holding the PushT zarr stores.

    `$TCFMP_PUSHT_DIR` if set, else `<repo root>/../shared/data/pusht`. Existence is not checked
    here; `resolve_pusht_zarr` does that.
    """
    env_dir = os.environ.get(PUSHT_DIR_ENV_VAR)
    if env_dir:
        return Path(env_dir).expanduser().resolve()
    return (repo_root().parent / "shared" / "data" / "pusht").resolve()


def resolve_pusht_zarr(path: str | Path | None = None, *, name: str = STANDARD_ZARR_NAME) -> Path:
    """Return the path of an existing PushT zarr store.

    Args:
        path: An explicit store path. When None, `pusht_data_dir() / name` is used.
        name: Store name inside the data folder, used only when `path` is None.

    Raises:
        FileNotFoundError: The store does not exist, or lacks one of the expected arrays. The
            message names the path and how to point the code at the data.
    """
    zarr_path = Path(path).expanduser().resolve() if path is not None else pusht_data_dir() / name
    if not zarr_path.is_dir():
        how = (
            "pass the store path explicitly (--zarr PATH)"
            if path is not None
            else f"set {PUSHT_DIR_ENV_VAR} to the folder holding {name}, or pass --zarr PATH"
        )
        raise FileNotFoundError(
            f"PushT zarr store not found: {zarr_path} does not exist or is not a directory. "
            f"Put the shared PushT data at {pusht_data_dir()} (see shared/data/pusht/README.md), or {how}."
        )
    return zarr_path


@dataclass(frozen=True)
class PushTEpisode:
    """One episode of a PushT zarr store.

    Attributes:
        index: Episode index in the store.
        state: (T, 5) float32 agent x, agent y, block x, block y, block angle.
        action: (T, 2) float32 absolute target agent position in [0, 512]^2.
        image: (T, 96, 96, 3) uint8 RGB frames, or None when read without images.
    """

    index: int
    state: np.ndarray
    action: np.ndarray
    image: np.ndarray | None

    def __len__(self) -> int:
        return len(self.state)


class PushTZarr:
    """Read access to a PushT zarr store; state, action and episode ends are held in memory.

    Images (2.8 GB as float32 for the standard set) are read from disk one episode at a time.
    """

    def __init__(self, path: str | Path | None = None, *, name: str = STANDARD_ZARR_NAME):
        """Open the store at `path` (default: the shared standard set, see `resolve_pusht_zarr`)."""
        import zarr  # lazy: the plugin loader imports this package

        self.path = resolve_pusht_zarr(path, name=name)
        group = zarr.open(str(self.path), mode="r")
        missing = [key for key in _REQUIRED_ARRAYS if key not in group]
        if missing:
            raise FileNotFoundError(
                f"{self.path} is not a PushT zarr store: arrays {missing} are missing "
                f"(expected {list(_REQUIRED_ARRAYS)})."
            )
        self._images = group["data/img"]
        self.state = np.asarray(group["data/state"][:], dtype=np.float32)
        self.action = np.asarray(group["data/action"][:], dtype=np.float32)
        self.episode_ends = np.asarray(group["meta/episode_ends"][:], dtype=np.int64)
        if self.episode_ends[-1] != len(self.state) or len(self.action) != len(self.state):
            raise ValueError(
                f"{self.path}: inconsistent store: last episode end {self.episode_ends[-1]}, "
                f"{len(self.state)} states, {len(self.action)} actions, {self._images.shape[0]} images."
            )

    @property
    def num_episodes(self) -> int:
        return len(self.episode_ends)

    @property
    def num_frames(self) -> int:
        return int(self.episode_ends[-1])

    @property
    def image_shape(self) -> tuple[int, int, int]:
        """(H, W, C) of one frame."""
        return tuple(self._images.shape[1:])

    @property
    def episode_starts(self) -> np.ndarray:
        """(E,) inclusive start index of each episode."""
        return np.concatenate([[0], self.episode_ends[:-1]])

    @property
    def episode_lengths(self) -> np.ndarray:
        return np.diff(self.episode_ends, prepend=0)

    def episode_bounds(self, index: int) -> tuple[int, int]:
        """(start, end) frame indices of episode `index`, end exclusive."""
        if not 0 <= index < self.num_episodes:
            raise IndexError(f"episode index must be in [0, {self.num_episodes}), got {index}")
        return int(self.episode_starts[index]), int(self.episode_ends[index])

    def read_images(self, start: int, end: int) -> np.ndarray:
        """(end - start, H, W, 3) uint8 frames; the float32 copy holds exact integers 0..255."""
        images = np.asarray(self._images[start:end])
        if images.dtype != np.uint8:
            images = np.clip(np.rint(images), 0, 255).astype(np.uint8)
        return images

    def episode(self, index: int, *, images: bool = True) -> PushTEpisode:
        """Episode `index`, with its frames when `images` is True."""
        start, end = self.episode_bounds(index)
        return PushTEpisode(
            index=index,
            state=self.state[start:end],
            action=self.action[start:end],
            image=self.read_images(start, end) if images else None,
        )
