"""Filtered behaviour cloning data for PushT (issue 13): a finished main-job run's own successful episodes
added to its human demonstrations.

The human demonstrations stop short of gym-pusht's success and the main job's failures are time-outs in the
last part of the alignment (BENCHMARKS.md, "Why episodes fail"). This script rolls the run's last checkpoint
out on seeds never used for evaluation (default 300000...; the tables use 100000... and 200000...), keeps
the episodes that succeed within gym-pusht's 300 steps, and merges them after the run's converted
demonstrations (`lerobot_tcfmp.data.pusht_rollout_demos`). A summary goes to `--summary` (atomic). Training on
the result is the ablation recipe `fbc` (`RECIPES=fbc bash benchmarks/ablations.sh`), the main job with
`--dataset.root` pointing here.

    python benchmarks/filtered_bc.py --run outputs/pusht_main_state_config_seed0 \
        --root outputs/filtered_bc/config_seed0/data \
        --summary benchmarks/results/recipe/filtered_bc/config_seed0.json
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("TQDM_DISABLE", "1")

from lerobot_tcfmp.benchmarking.provenance import git_info, machine_info  # noqa: E402
from lerobot_tcfmp.data.atomic import write_json_atomic  # noqa: E402
from lerobot_tcfmp.data.pusht_rollout_demos import build_filtered_bc_dataset  # noqa: E402

logger = logging.getLogger("filtered_bc")

DEFAULT_START_SEED = 300_000  # disjoint from the evaluation seeds of every table (100000..., 200000...)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--run", type=Path, required=True, help="a finished main-job run (its train/ and data/)")
    p.add_argument("--root", type=Path, required=True, help="the merged dataset (a new directory)")
    p.add_argument("--summary", type=Path, required=True, help="JSON summary of the collection")
    p.add_argument("--episodes", type=int, default=200, help="rollouts (default 200)")
    p.add_argument("--start-seed", type=int, default=DEFAULT_START_SEED)
    p.add_argument("--max-steps", type=int, default=300, help="episode limit of the rollouts (gym-pusht's 300)")
    p.add_argument("--batch-size", type=int, default=50, help="envs stepped together")
    p.add_argument("--device", default="cpu")
    return p


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    if args.summary.is_file() and args.root.is_dir():
        logger.info("%s and %s exist: nothing to do", args.summary, args.root)
        return 0
    model_dir = args.run / "train" / "checkpoints" / "last" / "pretrained_model"
    demos = args.run / "data"
    for path, what in ((model_dir / "config.json", "a finished training run"), (demos / "meta/info.json", "data")):
        if not path.is_file():
            raise SystemExit(f"--run {args.run} has no {path} ({what}): pass a finished main-job run directory")
    if args.root.exists():
        raise SystemExit(f"--root {args.root} exists without its --summary: delete it (rm -r {args.root}) and rerun")
    t0 = time.perf_counter()
    summary = build_filtered_bc_dataset(
        model_dir,
        demos,
        args.root,
        n_episodes=args.episodes,
        start_seed=args.start_seed,
        max_steps=args.max_steps,
        batch_size=args.batch_size,
        device=args.device,
    )
    info = json.loads((args.root / "meta/info.json").read_text())
    summary = {
        "benchmark": "filtered_bc_data",
        "run": str(args.run),
        "checkpoint": str(model_dir),
        "root": str(args.root),
        "demo_episodes": json.loads((demos / "meta/info.json").read_text())["total_episodes"],
        "merged_episodes": info["total_episodes"],
        "merged_frames": info["total_frames"],
        **summary,
        "wall_s": time.perf_counter() - t0,
        "command": ["python", "benchmarks/filtered_bc.py", *argv],
        "machine": machine_info(args.device),
        "git": git_info(),
        "created_utc": datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ"),
    }
    write_json_atomic(args.summary, summary)
    logger.info(
        "Kept %d of %d rollouts (%.0f %% success); %s holds %d episodes, %d frames",
        summary["kept_episodes"],
        args.episodes,
        summary["rollout_pc_success"],
        args.root,
        info["total_episodes"],
        info["total_frames"],
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
