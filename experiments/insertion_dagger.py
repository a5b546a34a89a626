"""One DAgger round for the bimanual insertion task (issue 14): a trained policy's rollouts, every visited
state labelled by the scripted expert, merged after the expert's demonstrations.

Behaviour cloning alone leaves the policy in states no demonstration covers once it drifts; the expert reads
the simulator and can label any of them (`lerobot_tcfmp.data.insertion_dagger`). This script rolls a
checkpoint out on seeds no table uses (default 300000...; evaluation uses 100000..., the demonstrations 0...),
writes the labelled frames after the demonstrations into `--root`, and a summary to `--summary` (atomic).
Training on the result: `python benchmarks/insertion_comparison.py ... --train-data <root>`.

    python experiments/insertion_dagger.py --checkpoint outputs/bench_runs/.../010000/pretrained_model \\
        --demos outputs/bench_data/insertion_low/base --noise low \\
        --root outputs/bench_data/insertion_low_dagger/r1 --summary benchmarks/results/insertion/dagger/r1.json
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import json
import logging
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from lerobot_tcfmp.benchmarking.insertion import NOISES
from lerobot_tcfmp.benchmarking.provenance import git_info, machine_info
from lerobot_tcfmp.data.insertion_dagger import build_dagger_dataset
from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED

logger = logging.getLogger("insertion_dagger")

DEFAULT_START_SEED = 300_000  # disjoint from the demonstrations (0...) and the evaluation seeds (100000...)
EVAL_SEED_SPAN = 1000  # evaluation seeds reserved from EVAL_START_SEED on (the tables use at most 100)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="the policy to roll out (a pretrained_model folder)")
    p.add_argument("--demos", type=Path, required=True, help="the expert demonstrations it was trained on")
    p.add_argument("--noise", required=True, choices=NOISES)
    p.add_argument("--root", type=Path, required=True, help="the merged dataset (a new directory)")
    p.add_argument("--summary", type=Path, required=True, help="JSON summary of the round")
    p.add_argument("--episodes", type=int, default=100, help="rollouts (default 100)")
    p.add_argument("--start-seed", type=int, default=DEFAULT_START_SEED)
    p.add_argument("--max-steps", type=int, default=EPISODE_LENGTH, help="episode limit (the env's 300)")
    p.add_argument("--batch-size", type=int, default=10, help="envs stepped together")
    p.add_argument("--device", default="cpu")
    return p


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    if args.summary.is_file() and args.root.is_dir():
        logger.info("%s and %s exist: nothing to do", args.summary, args.root)
        return 0
    if not (args.checkpoint / "config.json").is_file():
        raise SystemExit(f"--checkpoint {args.checkpoint} holds no config.json: pass a pretrained_model folder")
    if not (args.demos / "meta/info.json").is_file():
        raise SystemExit(f"--demos {args.demos} is not a LeRobotDataset (no meta/info.json)")
    rollout_seeds = range(args.start_seed, args.start_seed + args.episodes)
    generation = args.demos.parent / "generation.json"  # written by insertion_comparison.py's recording
    if generation.is_file():
        first, last = json.loads(generation.read_text())["seeds"]
        if rollout_seeds.start <= last and first < rollout_seeds.stop:
            raise SystemExit(
                f"--start-seed {args.start_seed}: the rollouts would reuse demonstration seeds {first}-{last}"
            )
    if rollout_seeds.start < EVAL_START_SEED + EVAL_SEED_SPAN and EVAL_START_SEED < rollout_seeds.stop:
        raise SystemExit(
            f"--start-seed {args.start_seed}: the rollouts would reuse evaluation seeds "
            f"{EVAL_START_SEED}-{EVAL_START_SEED + EVAL_SEED_SPAN - 1}; use {DEFAULT_START_SEED}"
        )
    if args.root.exists():
        raise SystemExit(f"--root {args.root} exists without its --summary: delete it (rm -r {args.root}) and rerun")
    t0 = time.perf_counter()
    summary = build_dagger_dataset(
        args.checkpoint,
        args.demos,
        args.root,
        noise=args.noise,
        n_episodes=args.episodes,
        start_seed=args.start_seed,
        max_steps=args.max_steps,
        batch_size=args.batch_size,
        device=args.device,
    )
    info = json.loads((args.root / "meta/info.json").read_text())
    summary = {
        "benchmark": "insertion_dagger_data",
        "checkpoint": str(args.checkpoint),
        "demos": str(args.demos),
        "noise": args.noise,
        "root": str(args.root),
        "demo_episodes": json.loads((args.demos / "meta/info.json").read_text())["total_episodes"],
        "merged_episodes": info["total_episodes"],
        "merged_frames": info["total_frames"],
        **summary,
        "wall_s": time.perf_counter() - t0,
        "command": ["python", "experiments/insertion_dagger.py", *argv],
        "machine": machine_info(args.device),
        "git": git_info(),
        "created_utc": datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ"),
    }
    write_json_atomic(args.summary, summary)
    logger.info("Rollouts %.0f %% success; %s holds %d episodes, %d frames", summary["rollout_pc_success"],
                args.root, info["total_episodes"], info["total_frames"])  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
