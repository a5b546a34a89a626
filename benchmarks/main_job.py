"""Run the README's main job (`examples/pusht_main.sh`) for one training seed and record its result.

Writes `<out>/main_job/<recipe>/seed<S>.json` atomically (`--recipe` names the run's recipe; `--train-flags`
passes extra tcfmp-train flags through the job's TRAIN_FLAGS, for ablations of the default): the printed
success rate and average max reward (lerobot-eval's eval_info.json), the wall time of the whole job,
the policy config and the git commit; skips a seed whose file exists (resumable). With `--curve`,
every intermediate checkpoint is also rolled out (same episodes and seeds, the saved sampler) for a
learning curve, with the training time at which it was saved.

    python benchmarks/main_job.py --seed 0 --recipe w32_20k --out benchmarks/results/recipe
    python benchmarks/main_job.py --seed 0 --recipe w64_12k \
        --train-flags "--policy.down_dims=[64,128,256] --steps=12000 --save_freq=3000"
    python benchmarks/main_job.py --seed 0 --adopt outputs/pusht_main_state_seed0 --log run.log  # record a finished run
    python benchmarks/main_job.py --mode image --seed 0 --recipe cpu_w16 --out benchmarks/results/image_recipe --curve
    python benchmarks/main_job.py --mode image --seed 0 --recipe cpu_w16_env1 --start-seed 200000 --curve \
        --train-flags="--policy.env_state_supervision_weight=1" --out benchmarks/results/image_recipe/validation
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import json
import logging
import os
import re
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.benchmarking.pusht import MODE_CONFIGS, evaluate_checkpoint
from lerobot_tcfmp.benchmarking.runs import list_checkpoints
from lerobot_tcfmp.files import write_json_atomic

# Offline and quiet, for this process and the main job it runs (set before anything imports huggingface_hub).
from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED

logger = logging.getLogger("main_job")
WALL_RE = re.compile(r"main job wall time ([0-9.]+) min")
LOG_TIME_RE = re.compile(r"INFO (\d{4}-\d\d-\d\d \d\d:\d\d:\d\d) .*?(step 500/|Checkpoint after step (\d+))")


def checkpoint_times(log_text: str) -> dict[int, float]:
    """Training seconds at each checkpoint, `step x seconds per step`, the rate measured between
    tcfmp-train's first log line (step 500) and its last checkpoint line (log stamps are whole seconds)."""
    first, stamps = None, {}
    for m in LOG_TIME_RE.finditer(log_text):
        t = datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S").timestamp()
        if m.group(3) is None:
            first = first if first is not None else t
        else:
            stamps[int(m.group(3))] = t
    if first is None or not stamps:
        return {}
    last = max(stamps)
    rate = (stamps[last] - first) / max(last - 500, 1)
    return {step: round(step * rate, 1) for step in stamps}


SAMPLER_FIELDS = ("solver", "num_inference_steps", "guidance_scale", "n_action_steps")


def _evaluated_config(saved: dict, reevaluated: bool, mode: str = "state") -> dict:
    """The policy config the evaluation ran with: the saved one, with an EVAL_ONLY rerun's sampler
    (the mode's config's current SAMPLER_FIELDS, as examples/pusht_main.sh passes them)."""
    if not reevaluated:
        return saved
    current = json.loads(MODE_CONFIGS[mode].read_text())["policy"]
    return {**saved, **{k: current[k] for k in SAMPLER_FIELDS}}


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--mode", choices=tuple(MODE_CONFIGS), default="state", help="the job's MODE (state or image)")
    p.add_argument("--recipe", required=True, help="name of the recipe (the result folder)")
    p.add_argument("--train-flags", default="", help="extra tcfmp-train flags (the job's TRAIN_FLAGS)")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results/recipe")
    p.add_argument(
        "--run-dir",
        type=Path,
        default=None,
        help="OUT of the main job (default outputs/pusht_main_<mode>_<recipe>_seed<S>)",
    )
    p.add_argument("--adopt", type=Path, default=None, help="record a finished main-job directory instead of running")
    p.add_argument("--log", type=Path, default=None, help="with --adopt: the job's stdout/stderr")
    p.add_argument("--commit", default=None, help="with --adopt: the git commit the run was made with")
    p.add_argument(
        "--reeval-log",
        type=Path,
        default=None,
        help="with --adopt: log of an `EVAL_ONLY=1` rerun of the job's evaluation with the current "
        "sampler; its eval_<time> folder replaces eval/, the first evaluation is kept as first_eval",
    )
    p.add_argument("--curve", action="store_true", help="also roll out every intermediate checkpoint")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument(
        "--start-seed",
        type=int,
        default=EVAL_START_SEED,
        help="first evaluation seed of the job and the curve (the job's EVAL_SEED): the test range by default; "
        "200000 (validation) for a run that chooses a setting",
    )
    argv = sys.argv[1:] if argv is None else list(argv)
    args = p.parse_args(argv)

    result_path = args.out / "main_job" / args.recipe / f"seed{args.seed}.json"
    if result_path.is_file() and args.reeval_log is None:
        recorded = json.loads(result_path.read_text()).get("eval_start_seed", EVAL_START_SEED)
        if recorded != args.start_seed:
            raise SystemExit(
                f"{result_path} holds a run evaluated from seed {recorded}, not {args.start_seed}: pass another --out "
                "(e.g. <out>/validation for the validation range)."
            )
        logger.info("%s exists: nothing to do", result_path)
        return 0
    run_dir = args.adopt or args.run_dir or REPO_ROOT / f"outputs/pusht_main_{args.mode}_{args.recipe}_seed{args.seed}"
    if args.adopt is None:
        env = dict(
            os.environ,
            MODE=args.mode,
            SEED=str(args.seed),
            OUT=str(run_dir),
            EPISODES=str(args.episodes),
            EVAL_SEED=str(args.start_seed),
            TRAIN_FLAGS=args.train_flags,
        )
        t0 = time.perf_counter()
        proc = subprocess.run(
            ["bash", str(REPO_ROOT / "examples/pusht_main.sh")], env=env, cwd=REPO_ROOT, capture_output=True, text=True
        )
        wall_s = time.perf_counter() - t0
        log_text = proc.stdout + proc.stderr
        (run_dir / "main_job.log").parent.mkdir(parents=True, exist_ok=True)
        (run_dir / "main_job.log").write_text(log_text)
        if proc.returncode != 0:
            sys.stderr.write(log_text[-5000:])
            raise SystemExit(f"main job failed with exit status {proc.returncode}; log: {run_dir / 'main_job.log'}")
    else:
        log_text = args.log.read_text() if args.log else ""
        m = WALL_RE.search(log_text)
        wall_s = float(m.group(1)) * 60 if m else None
    printed = [line for line in log_text.splitlines() if line.startswith("TC-FMP on PushT")]
    eval_dir = run_dir / "eval"
    first_eval = None
    if args.reeval_log is not None:
        first_info = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
        first_eval = {
            "printed": printed[-1] if printed else None,
            "pc_success": float(first_info["pc_success"]),
            "avg_max_reward": float(first_info["avg_max_reward"]),
            "policy_config": json.loads((run_dir / "train/checkpoints/last/pretrained_model/config.json").read_text()),
        }
        reeval_text = args.reeval_log.read_text()
        candidates = sorted(run_dir.glob("eval_*T*Z"))
        if not candidates:
            raise SystemExit(f"no eval_<time> folder in {run_dir}: run EVAL_ONLY=1 first")
        eval_dir = candidates[-1]
        printed = [line for line in reeval_text.splitlines() if line.startswith("TC-FMP on PushT")]
    eval_info = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
    last = run_dir / "train" / "checkpoints" / "last" / "pretrained_model"
    result = {
        "benchmark": "main_job",
        "seed": args.seed,
        "recipe": args.recipe,
        "mode": args.mode,
        "command": ("MODE=image " if args.mode == "image" else "")
        + f"SEED={args.seed}"
        + (f" TRAIN_FLAGS='{args.train_flags}'" if args.train_flags else "")
        + (f" EVAL_SEED={args.start_seed}" if args.start_seed != EVAL_START_SEED else "")
        + " bash examples/pusht_main.sh",
        "wall_s": wall_s,
        "printed": printed[-1] if printed else None,
        "n_episodes": int(eval_info["n_episodes"]),
        "pc_success": float(eval_info["pc_success"]),
        "avg_max_reward": float(eval_info["avg_max_reward"]),
        "eval_ep_s": float(eval_info["eval_ep_s"]),
        "eval_start_seed": args.start_seed,
        "policy_config": _evaluated_config(
            json.loads((last / "config.json").read_text()), args.reeval_log is not None, args.mode
        ),
        "eval_dir": eval_dir.name,
        "first_eval": first_eval,
        "train_config": {
            k: v
            for k, v in json.loads((last / "train_config.json").read_text()).items()
            if k in ("steps", "batch_size", "seed", "save_freq", "optimizer", "scheduler")
        },
        "machine": machine_info("cpu"),
        "git": {"commit": args.commit, "dirty": False} if args.adopt and args.commit else git_info(),
        "created_utc": datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ"),
    }
    if args.curve:
        times = checkpoint_times(log_text)
        curve = []
        for step, model_dir in list_checkpoints(run_dir / "train"):
            logger.info("Learning curve: checkpoint at step %d", step)
            numbers = evaluate_checkpoint(
                model_dir, args.mode, n_episodes=args.episodes, batch_size=50, start_seed=args.start_seed
            )
            curve.append(
                {
                    "step": step,
                    "train_s": times.get(step),
                    **{
                        k: numbers[k]
                        for k in ("n_episodes", "pc_success", "avg_max_reward", "eval_ep_s", "successes", "max_rewards")
                    },
                }
            )
        result["learning_curve"] = curve
    if "learning_curve" not in result and result_path.is_file():  # a re-evaluation keeps the recorded curve
        previous = json.loads(result_path.read_text())
        if "learning_curve" in previous:
            result["learning_curve"] = previous["learning_curve"]
    write_json_atomic(result_path, result)
    logger.info("Wrote %s: %s", result_path, result["printed"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
