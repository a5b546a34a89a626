"""`tcfmp-generate-insertion`: record the scripted expert's bimanual insertion demonstrations as a LeRobotDataset
(`data/insertion_demos.py`); only successful episodes are kept.

    tcfmp-generate-insertion --root /tmp/insertion --episodes 200 --noise low
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lerobot_tcfmp.data.insertion_demos import generate
from lerobot_tcfmp.envs.bimanual_insertion.constants import CAMERAS, EPISODE_LENGTH, IMAGE_SIZE, NOISE_CHOICES
from lerobot_tcfmp.envs.bimanual_insertion.prompts import PROMPTS
from lerobot_tcfmp.files import sigterm_raises


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tcfmp-generate-insertion",
        description="Record scripted expert demonstrations of the bimanual insertion task as a "
        "LeRobotDataset "
        "(v3). Only successful episodes are kept.",
    )
    p.add_argument("--root", type=Path, required=True, help="output folder (must not exist unless --overwrite)")
    p.add_argument("--repo-id", default="local/bimanual_insertion", help="dataset repo id stored in the metadata")
    p.add_argument("--episodes", type=int, default=200, help="number of successful episodes to record")
    p.add_argument("--noise", choices=NOISE_CHOICES, default="none", help="action and observation noise level")
    p.add_argument("--images", action="store_true", help="also record camera images")
    p.add_argument(
        "--cameras", default=",".join(CAMERAS), help=f"comma-separated cameras with --images, among {CAMERAS}"
    )
    p.add_argument("--image-size", type=int, default=IMAGE_SIZE, help="square image size in pixels")
    p.add_argument("--videos", action="store_true", help="store images as MP4 videos instead of PNG images")
    p.add_argument(
        "--instruction",
        default="P1",
        help=f"task instruction: one of {list(PROMPTS)} or any string (default P1)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the first attempt (attempt i uses seed + i)")
    p.add_argument("--max-steps", type=int, default=EPISODE_LENGTH, help="step limit of an episode")
    p.add_argument("--max-attempts", type=int, default=None, help="give up after this many (default 2 x episodes)")
    p.add_argument("--overwrite", action="store_true", help="delete --root first if it exists")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        raise SystemExit(f"--episodes must be >= 1, got {args.episodes}")
    cameras = tuple(c.strip() for c in args.cameras.split(",") if c.strip())
    bad = [c for c in cameras if c not in CAMERAS]
    if bad:
        raise SystemExit(f"--cameras must be among {CAMERAS}, got unknown {bad}")
    with sigterm_raises():  # SIGTERM cleans up like Ctrl-C: no partial root is left
        summary = _generate_from_args(args, cameras)
    print(
        f"kept {summary['kept']} episodes ({summary['frames']} frames), discarded {summary['discarded']} of "
        f"{summary['attempts']} attempts {summary['failures'] or ''}, in {summary['seconds']:.1f} s "
        f"-> {summary['root']}"
    )


def _generate_from_args(args: argparse.Namespace, cameras: tuple[str, ...]) -> dict:
    return generate(
        root=args.root,
        repo_id=args.repo_id,
        episodes=args.episodes,
        noise=args.noise,
        images=args.images,
        cameras=cameras,
        image_size=args.image_size,
        use_videos=args.videos,
        instruction=args.instruction,
        seed=args.seed,
        max_steps=args.max_steps,
        max_attempts=args.max_attempts,
        overwrite=args.overwrite,
        progress=not args.no_progress,
    )


if __name__ == "__main__":
    main()
