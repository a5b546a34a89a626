"""Where a trained policy's insertion episodes end (issue 14): every episode's last state classified from the
simulator's true state (`lerobot_tcfmp.benchmarking.insertion_failures`), rolled out through LeRobot's eval code
on the Table II evaluation seeds (100000, ...).

    python benchmarks/insertion_failures.py --checkpoint outputs/bench_runs/.../020000/pretrained_model \\
        --name dagger0_seed1_20k [--noise low] [--episodes 100] [--override n_action_steps=1]
    python benchmarks/insertion_failures.py --checkpoint expert --name expert   # the scripted expert, for reference

Writes `<out>/insertion/failures/<name>.json` (per-episode traces and the summary); `benchmarks/report.py`
renders the table.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL, registers the gym id and the env type)
from lerobot_tcfmp.benchmarking.checkpoint_eval import EVAL_START_SEED
from lerobot_tcfmp.benchmarking.episode_recorder import record_rollouts
from lerobot_tcfmp.benchmarking.insertion import checkpoint_obs_type
from lerobot_tcfmp.benchmarking.insertion_failures import InsertionTraceRecorder, expert_rollouts, summarize
from lerobot_tcfmp.benchmarking.provenance import git_info, machine_info
from lerobot_tcfmp.data.atomic import write_json_atomic
from lerobot_tcfmp.envs.bimanual_insertion.noise import NOISE_LEVELS

logger = logging.getLogger("insertion_failures")

EXPERT = "expert"  # --checkpoint expert: the scripted expert's episodes, the reference row


def averaged_from(checkpoint: Path) -> list[str] | None:
    """The checkpoints an averaged folder (`benchmarks/checkpoint_average.py`) was made from; None otherwise."""
    from lerobot_tcfmp.benchmarking.checkpoint_average import PROVENANCE_FILE

    path = checkpoint / PROVENANCE_FILE
    return json.loads(path.read_text())["checkpoints"] if path.is_file() else None


def build_parser() -> argparse.ArgumentParser:
    from insertion_noise_split import add_checkpoint_rollout_args

    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_checkpoint_rollout_args(p, episodes=100)
    p.add_argument("--noise", default="low", choices=list(NOISE_LEVELS))
    return p


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    overrides = dict(args.override)
    if str(args.checkpoint) == EXPERT:
        t0 = time.perf_counter()
        episodes = expert_rollouts(args.noise, args.episodes, EVAL_START_SEED, args.episode_length)
        numbers = {
            "pc_success": 100.0 * sum(e["success"] for e in episodes) / len(episodes),
            "eval_ep_s": (time.perf_counter() - t0) / len(episodes),
        }
    else:
        if not (args.checkpoint / "config.json").is_file():
            raise SystemExit(
                f"{args.checkpoint} holds no config.json: pass a checkpoint's pretrained_model folder "
                f"(or '{EXPERT}' for the scripted expert)"
            )
        from lerobot_tcfmp.envs.configs import BimanualInsertionEnvConfig

        env_cfg = BimanualInsertionEnvConfig(
            noise=args.noise,
            obs_type=checkpoint_obs_type(args.checkpoint),
            instruction=args.instruction,
            episode_length=args.episode_length,
        )
        records, numbers = record_rollouts(
            args.checkpoint,
            env_cfg,
            InsertionTraceRecorder,
            n_episodes=args.episodes,
            start_seed=EVAL_START_SEED,
            batch_size=args.eval_batch_size,
            policy_overrides=overrides,
        )
        episodes = [{k: v for k, v in rec.items() if not k.startswith("_")} for rec in records]
    summary = summarize(episodes)
    result = {
        "benchmark": "insertion_failures",
        "command": ["python", "benchmarks/insertion_failures.py", *(argv if argv is not None else sys.argv[1:])],
        "checkpoint": str(args.checkpoint),
        "noise": args.noise,
        "episodes": args.episodes,
        "start_seed": EVAL_START_SEED,
        "policy_overrides": overrides,
        "averaged_from": averaged_from(args.checkpoint),
        "pc_success": numbers["pc_success"],
        "eval_ep_s": numbers["eval_ep_s"],
        "summary": summary,
        "per_episode": episodes,
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    path = args.out / "insertion" / "failures" / f"{args.name}.json"
    write_json_atomic(path, result)
    logger.info("%s: %s -> %s", args.name, summary["counts"], path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
