"""`tcfmp-convert-pusht`: the PushT zarr demonstrations -> a local LeRobotDataset v3 (`data/pusht_converter.py`),
or both goals' sets merged (`--two-goal`, `data/pusht_two_goal.py`); `--verify` checks an existing root.

    tcfmp-convert-pusht --root /tmp/pusht_lerobot --environment-state
    tcfmp-convert-pusht --root /tmp/pusht_lerobot --environment-state --verify
    tcfmp-convert-pusht --root /tmp/pusht_two_goal --two-goal --no-images --environment-state \
        --paraphrases configs/instructions/two_goal.json    # ships the table: --policy.instruction_paraphrases=dataset
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path

from lerobot_tcfmp.data.pusht_converter import (
    DEFAULT_INSTRUCTION,
    DEFAULT_REPO_ID,
    ConversionArgumentError,
    check_converted,
    convert_pusht,
)
from lerobot_tcfmp.data.pusht_source import GOAL_ZARR_NAMES, PUSHT_DIR_ENV_VAR, STANDARD_ZARR_NAME, pusht_data_dir
from lerobot_tcfmp.envs.pusht_goal.goals import GOAL_NAMES, INSTRUCTIONS
from lerobot_tcfmp.files import sigterm_raises, write_json_atomic
from lerobot_tcfmp.instructions.paraphrases import DATASET_TABLE, check_table_covers, load_paraphrase_table

logger = logging.getLogger(__name__)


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
    parser.add_argument(
        "--repo-id",
        default=None,
        help=f"dataset repo id (default: {DEFAULT_REPO_ID}; local/pusht_two_goal with --two-goal)",
    )
    parser.add_argument(
        "--instruction",
        default=None,
        help=f"task string of every frame (default: {DEFAULT_INSTRUCTION!r}; with --goal, the goal's instruction)",
    )
    parser.add_argument(
        "--goal",
        choices=GOAL_NAMES,
        default=None,
        help="convert the set recorded with this goal (default --zarr: its store), task = its instruction",
    )
    parser.add_argument(
        "--two-goal",
        action="store_true",
        help="convert both goals' sets and merge them into one dataset, each episode's task naming its goal",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        metavar="N",
        help="convert only the first N episodes (with --two-goal: of each set)",
    )
    parser.add_argument(
        "--environment-state",
        action="store_true",
        help="also write observation.environment_state (16 gym-pusht keypoints of the block)",
    )
    parser.add_argument(
        "--paraphrases",
        type=Path,
        default=None,
        metavar="FILE",
        help="a paraphrase table for the dataset's tasks (e.g. configs/instructions/pusht.json), shipped as "
        "<root>/meta/instruction_paraphrases.json; train with --policy.instruction_paraphrases=dataset",
    )
    parser.add_argument("--no-images", action="store_true", help="omit observation.image (much faster)")
    parser.add_argument("--image-writer-threads", type=int, default=4, help="PNG writer threads (default: %(default)s)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument(
        "--verify",
        action="store_true",
        help="write nothing; check that --root holds this conversion complete (exit 0) or not (exit 1)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point `tcfmp-convert-pusht`; exits with status 2 on a usage error."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # force: importing lerobot has already configured the root logger (at WARNING).
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    import datasets

    datasets.disable_progress_bars()  # one bar per episode from `datasets.Dataset.map` otherwise
    if args.two_goal:
        clash = [
            flag
            for flag, value in (("--zarr", args.zarr), ("--instruction", args.instruction), ("--goal", args.goal))
            if value is not None
        ]
        if clash:
            parser.error(f"--two-goal takes both shared sets and their goal instructions; drop {', '.join(clash)}")
    if args.verify:
        return _verify(parser, args)
    from lerobot_tcfmp.data.pusht_two_goal import TWO_GOAL_REPO_ID, convert_two_goal_pusht

    common = dict(
        num_episodes=args.episodes,
        images=not args.no_images,
        environment_state=args.environment_state,
        image_writer_threads=args.image_writer_threads,
        progress=not args.no_progress,
    )
    try:
        table = _paraphrase_table(args)  # checked before anything is converted
        with sigterm_raises():  # SIGTERM cleans up like Ctrl-C: no partial root is left
            if args.two_goal:
                root = convert_two_goal_pusht(args.root, repo_id=args.repo_id or TWO_GOAL_REPO_ID, **common)
            else:
                root = convert_pusht(
                    args.root,
                    zarr_path=_zarr_path(args),
                    repo_id=args.repo_id or DEFAULT_REPO_ID,
                    instruction=_instruction(args),
                    **common,
                )
        if table is not None:
            write_json_atomic(
                Path(root) / DATASET_TABLE,
                {"description": f"tcfmp-convert-pusht --paraphrases {args.paraphrases}", "paraphrases": table},
            )
    except (FileExistsError, FileNotFoundError, ConversionArgumentError, ValueError) as err:
        parser.error(str(err))
    return 0


def _paraphrase_table(args: argparse.Namespace) -> dict[str, list[str]] | None:
    """The `--paraphrases` table, checked against the tasks this conversion writes."""
    if args.paraphrases is None:
        return None
    table = load_paraphrase_table(args.paraphrases)
    check_table_covers(table, list(INSTRUCTIONS.values()) if args.two_goal else [_instruction(args)])
    return {task: list(phrasings) for task, phrasings in table.items()}


def _zarr_path(args: argparse.Namespace) -> Path | None:
    if args.zarr is None and args.goal is not None:
        return pusht_data_dir() / GOAL_ZARR_NAMES[args.goal]
    return args.zarr


def _instruction(args: argparse.Namespace) -> str:
    if args.instruction is not None:
        return args.instruction
    return INSTRUCTIONS[args.goal] if args.goal is not None else DEFAULT_INSTRUCTION


def _verify(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    if args.root is None:
        parser.error("--verify needs --root")
    flags = dict(num_episodes=args.episodes, images=not args.no_images, environment_state=args.environment_state)
    try:
        if args.two_goal:
            from lerobot_tcfmp.data.pusht_two_goal import check_two_goal

            problems = check_two_goal(args.root, **flags)
        else:
            problems = check_converted(args.root, zarr_path=_zarr_path(args), **flags)
    except (FileNotFoundError, ConversionArgumentError) as err:
        parser.error(str(err))
    for problem in problems:
        logger.error("%s is not a complete conversion: %s", args.root, problem)
    if not problems:
        logger.info("%s is a complete conversion of its source", args.root)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
