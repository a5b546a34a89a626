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

Example:
    tcfmp-convert-pusht --root /tmp/pusht_lerobot --environment-state
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Sequence
from pathlib import Path

from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_tcfmp.data.pusht_keypoints import ENV_STATE_DIM, NUM_KEYPOINTS, keypoints_from_state
from lerobot_tcfmp.data.pusht_source import PUSHT_DIR_ENV_VAR, STANDARD_ZARR_NAME, PushTZarr, pusht_data_dir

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
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from tqdm import tqdm

    root = Path(root).expanduser().resolve() if root is not None else default_root(repo_id)
    if root.exists():
        raise FileExistsError(
            f"Output root {root} already exists; a LeRobotDataset is created into a new directory. "
            f"Delete it (rm -r {root}) or pass another --root."
        )
    if not instruction.strip():
        raise ConversionArgumentError(
            f"instruction (--instruction) must be a non-empty string, got {instruction!r}"
        )
    source = PushTZarr(zarr_path)
    if num_episodes is None:
        num_episodes = source.num_episodes
    if not 1 <= num_episodes <= source.num_episodes:
        raise ConversionArgumentError(
            f"num_episodes (--episodes) must be in [1, {source.num_episodes}] for {source.path}, "
            f"got {num_episodes}"
        )

    features = pusht_features(
        images=images, environment_state=environment_state, image_shape=source.image_shape
    )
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
    dataset = LeRobotDataset.create(
        repo_id=repo_id,
        fps=PUSHT_FPS,
        features=features,
        root=root,
        robot_type="pusht",
        use_videos=False,
        image_writer_threads=image_writer_threads if images else 0,
    )
    try:
        for index in tqdm(range(num_episodes), desc="episodes", unit="ep", disable=not progress):
            episode = source.episode(index, images=images)
            env_state = keypoints_from_state(episode.state) if environment_state else None  # (T, 16)
            for t in range(len(episode)):
                frame = {
                    OBS_STATE: episode.state[t, :2],
                    ACTION: episode.action[t],
                    "task": instruction,
                }
                if images:
                    frame[OBS_IMAGE] = episode.image[t]
                if env_state is not None:
                    frame[OBS_ENV_STATE] = env_state[t]
                dataset.add_frame(frame)
            dataset.save_episode()
    finally:
        dataset.finalize()
    logger.info(
        "Wrote %d episodes, %d frames to %s in %.1f s",
        dataset.meta.total_episodes,
        dataset.meta.total_frames,
        root,
        time.perf_counter() - start_time,
    )
    return root


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tcfmp-convert-pusht",
        description="Convert the PushT zarr demonstrations into a local LeRobotDataset v3 "
        "(image features, no video codec), with one instruction as the task of every frame.",
    )
    parser.add_argument(
        "--zarr",
        type=Path,
        default=None,
        help=f"input zarr store (default: {STANDARD_ZARR_NAME} in ${PUSHT_DIR_ENV_VAR}, "
        f"else <repo>/../shared/data/pusht; now {pusht_data_dir() / STANDARD_ZARR_NAME})",
    )
    parser.add_argument(
        "--root",
        type=Path,
        default=None,
        help="output directory, must not exist (default: $HF_LEROBOT_HOME/<repo-id>)",
    )
    parser.add_argument("--repo-id", default=DEFAULT_REPO_ID, help="dataset repo id (default: %(default)s)")
    parser.add_argument(
        "--instruction", default=DEFAULT_INSTRUCTION, help="task string of every frame (default: %(default)r)"
    )
    parser.add_argument(
        "--episodes", type=int, default=None, metavar="N", help="convert only the first N episodes"
    )
    parser.add_argument(
        "--environment-state",
        action="store_true",
        help="also write observation.environment_state (16 gym-pusht keypoints of the block)",
    )
    parser.add_argument("--no-images", action="store_true", help="omit observation.image (much faster)")
    parser.add_argument(
        "--image-writer-threads", type=int, default=4, help="PNG writer threads (default: %(default)s)"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point `tcfmp-convert-pusht`; exits with status 2 on a usage error."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # force: importing lerobot has already configured the root logger (at WARNING).
    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True
    )
    import datasets

    datasets.disable_progress_bars()  # one bar per episode from `datasets.Dataset.map` otherwise
    try:
        convert_pusht(
            args.root,
            zarr_path=args.zarr,
            repo_id=args.repo_id,
            instruction=args.instruction,
            num_episodes=args.episodes,
            images=not args.no_images,
            environment_state=args.environment_state,
            image_writer_threads=args.image_writer_threads,
            progress=not args.no_progress,
        )
    except (FileExistsError, FileNotFoundError, ConversionArgumentError) as err:
        parser.error(str(err))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
