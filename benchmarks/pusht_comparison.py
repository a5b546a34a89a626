"""PushT comparison runner (TC-FMP paper, Table I): train one method, evaluate all its checkpoints.

One call = one (method, mode, seed) run:
1. convert the offline PushT demonstrations once per mode into a cache (`<data-root>/<mode>`; all 206
   episodes; state = `--no-images --environment-state`, image = 96 x 96 frames + agent position);
2. train with `tcfmp-train` (lerobot-train's flags; K evenly spaced checkpoints, `--save_freq=steps/K`);
3. evaluate EVERY checkpoint in gym-pusht with LeRobot's eval code (`lerobot_tcfmp.benchmarking.pusht`),
   same seeds (100000, 100001, ...) for every method;
4. write `<out>/pusht/<mode>/<method>/seed<S>_<host>_<UTC timestamp>.json` atomically; while the
   checkpoints are evaluated, `<same name>.partial.json` holds the numbers so far, and the same command with
   `--resume` continues such a run (no training; only the checkpoints it lacks).

Methods (same data, steps, batch size, peak learning rate, seed and eval seeds for all: the comparison's
protocol, `benchmarks/comparison_protocol.py`):
- tcfmp_p1 .. tcfmp_p4: TC-FMP with the paper's prompt P1..P4 (text, CFG, the mode config's sampler and steps);
- fmp: the same network without text (`use_text=false`, `cfg_drop_prob=0`), the same sampler (solver and
  steps of the mode's config; the 4000-step results of session 2 ran FMP with Euler-3 against TC-FMP's
  Heun-3, a confound this removes);
- sfp: Streaming Flow Policy (policy type `sfp` of this package): same observations, horizons and image
  encoder; its velocity network is a FiLM MLP over one action (`SFP_HIDDEN_DIMS`), so "the same widths"
  does not apply: the result file records its parameter count;
- diffusion: LeRobot's built-in diffusion policy with the same U-Net widths and the PushT recipe's other
  settings, except the learning rate (the comparison's, not its preset 1e-4) and `observation.environment_state`
  min/max-normalised (its default mapping leaves it raw).

    python benchmarks/pusht_comparison.py --method tcfmp_p1 --mode state --seed 0
    python benchmarks/pusht_comparison.py --method diffusion --mode state --seed 0 \
        --diffusion-inference-steps 10
    python benchmarks/pusht_comparison.py --method fmp --mode state --seed 0 --quick --out /tmp/res
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

from comparison_protocol import load_config, table_lr

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT
from lerobot_tcfmp.benchmarking.pusht import (
    METHODS,
    MODE_CONFIGS,
    OBS_TYPES,
    PROMPTS,
    PUSHT_EPISODE_LENGTH,
    SFP_HIDDEN_DIMS,
    evaluate_checkpoint,
    method_flags,
    mode_defaults,
)
from lerobot_tcfmp.benchmarking.runs import (
    QUICK_COMMON,
    add_resume_flag,
    budget_flags,
    result_header,
    run_budget,
    run_name,
    runner_main,
    tcfmp_train_command,
    train_and_evaluate,
)
from lerobot_tcfmp.rollout.evaluate import EVAL_BATCH_SIZE, EVAL_START_SEED

logger = logging.getLogger("pusht_comparison")

CONVERT_FLAGS = {"state": ["--no-images", "--environment-state"], "image": []}
PUSHT_EPISODES = 206
DEFAULT_CHECKPOINTS = 10
DEFAULT_EVAL_EPISODES = 50
QUICK = {**QUICK_COMMON, "episodes_converted": 3, "max_episode_steps": 50}


def ensure_dataset(data_root: Path, mode: str, episodes: int | None, zarr: Path | None) -> Path:
    """Convert the PushT demonstrations for `mode` once; return the cached dataset root.

    Converts into a temporary sibling and renames it, so concurrent runs never see a half-written cache.
    """
    name = mode if episodes is None else f"{mode}_first{episodes}"
    root = (data_root / name).resolve()
    if (root / "meta" / "info.json").is_file():
        logger.info("Using cached dataset %s", root)
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    tmp = root.parent / f".{name}.tmp{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    cmd = [
        sys.executable,
        "-m",
        "lerobot_tcfmp.scripts.convert_pusht",
        "--root",
        str(tmp),
        "--no-progress",
        *CONVERT_FLAGS[mode],
    ]
    if episodes is not None:
        cmd += ["--episodes", str(episodes)]
    if zarr is not None:
        cmd += ["--zarr", str(zarr)]
    logger.info("Converting PushT (%s) -> %s: %s", mode, root, " ".join(cmd))
    subprocess.run(cmd, check=True)
    try:
        tmp.rename(root)
    except OSError:  # another run finished first
        if not (root / "meta" / "info.json").is_file():
            raise
        shutil.rmtree(tmp, ignore_errors=True)
    return root


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--method", required=True, choices=METHODS)
    p.add_argument("--mode", required=True, choices=sorted(OBS_TYPES))
    p.add_argument("--seed", required=True, type=int, help="training seed (eval seeds are fixed)")
    p.add_argument("--steps", type=int, default=None, help="training steps (default: the mode's config)")
    p.add_argument("--checkpoints", type=int, default=None, help="evenly spaced checkpoints (default 10)")
    p.add_argument("--episodes", type=int, default=None, help="eval episodes per checkpoint (default 50)")
    p.add_argument("--batch-size", type=int, default=None, help="training batch (default: the mode's config)")
    p.add_argument(
        "--down-dims",
        type=int,
        nargs="+",
        default=None,
        help="U-Net widths for every method (default: the mode's TC-FMP config)",
    )
    p.add_argument(
        "--diffusion-inference-steps",
        type=int,
        default=None,
        help="diffusion only: sample with DDIM in N steps instead of DDPM-100",
    )
    p.add_argument(
        "--lr",
        type=float,
        default=None,
        help="peak learning rate, any method (default: the mode config's, benchmarks/comparison_protocol.py)",
    )
    p.add_argument("--eval-batch-size", type=int, default=EVAL_BATCH_SIZE, help="parallel envs (default 10)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--quick", action="store_true", help=f"smoke-test budget {QUICK}; result flagged quick")
    p.add_argument(
        "--data-root",
        type=Path,
        default=REPO_ROOT / "outputs/bench_data",
        help="cache of converted datasets, one folder per mode (default outputs/bench_data)",
    )
    p.add_argument("--zarr", type=Path, default=None, help="PushT zarr store (default: the shared copy)")
    p.add_argument(
        "--work-dir",
        type=Path,
        default=None,
        help="training runs go here (default outputs/bench_runs; with --quick <out>/_work)",
    )
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    p.add_argument(
        "--delete-checkpoints",
        action="store_true",
        help="delete the run's checkpoints once they are evaluated (kept by default)",
    )
    add_resume_flag(p)
    return p


def lr_flags(method: str, mode: str, lr: float | None) -> list[str]:
    """`--lr` for any method; by default the comparison's peak learning rate (`comparison_protocol`: the mode
    config's, the same for every method; the baselines' presets, 1e-4, were set for much longer runs)."""
    return [f"--policy.optimizer_lr={table_lr(method, load_config(MODE_CONFIGS[mode])) if lr is None else lr}"]


def run(args: argparse.Namespace) -> Path:
    quick = args.quick
    if args.lr is not None and not args.lr > 0:
        raise SystemExit(f"--lr must be > 0, got {args.lr}")
    budget = run_budget(args, mode_defaults(args.mode), QUICK, DEFAULT_CHECKPOINTS, DEFAULT_EVAL_EPISODES)
    n_ckpt, episodes = budget["checkpoints"], budget["episodes"]
    down_dims, diff_steps = budget["down_dims"], budget["diffusion_inference_steps"]
    n_converted = QUICK["episodes_converted"] if quick else None
    max_episode_steps = QUICK["max_episode_steps"] if quick else PUSHT_EPISODE_LENGTH

    name = run_name(args.seed)
    result_path = args.out / "pusht" / args.mode / args.method / f"{name}.json"
    work_dir = args.work_dir or (args.out / "_work" if quick else REPO_ROOT / "outputs/bench_runs")
    train_dir = (work_dir / args.mode / args.method / name).resolve()

    dataset_root = ensure_dataset(args.data_root, args.mode, n_converted, args.zarr)
    n_episodes_data = json.loads((dataset_root / "meta/info.json").read_text())["total_episodes"]

    train_cmd = [
        *tcfmp_train_command(),
        *method_flags(
            args.method, args.mode, down_dims, diff_steps, QUICK["sfp_hidden_dims"] if quick else SFP_HIDDEN_DIMS
        ),
        *lr_flags(args.method, args.mode, args.lr),
        "--dataset.repo_id=local/pusht",
        f"--dataset.root={dataset_root}",
        f"--output_dir={train_dir}",
        f"--job_name={args.method}_{args.mode}_seed{args.seed}",
        *budget_flags(budget, args.seed, args.device),
    ]
    result = {
        **result_header(args, "pusht_comparison", "benchmarks/pusht_comparison.py", budget),
        "mode": args.mode,
        "instruction": PROMPTS.get(args.method),
        "data": {
            "dataset_root": str(dataset_root),
            "zarr": str(args.zarr) if args.zarr else "shared pusht_cchi_v7_replay.zarr",
            "episodes": n_episodes_data,
            "all_episodes": n_episodes_data == PUSHT_EPISODES,
            "description": (
                f"PushT human demonstrations (pusht_cchi_v7_replay), {n_episodes_data} of {PUSHT_EPISODES} "
                "episodes, converted with tcfmp-convert-pusht " + " ".join(CONVERT_FLAGS[args.mode])
            ).strip(),
        },
        "eval": {
            "env": "gym-pusht PushT-v0 via lerobot.envs (SyncVectorEnv)",
            "obs_type": OBS_TYPES[args.mode],
            "episodes_per_checkpoint": episodes,
            "batch_size": min(args.eval_batch_size, episodes),
            "start_seed": EVAL_START_SEED,
            "seeds": list(range(EVAL_START_SEED, EVAL_START_SEED + episodes)),
            "max_episode_steps": max_episode_steps,
            "code": "lerobot.scripts.lerobot_eval.eval_policy_all (in-process), max_episodes_rendered=0",
        },
        "created_utc": name.rsplit("_", 1)[1],
    }

    def evaluate(model_dir: Path) -> dict:
        return evaluate_checkpoint(
            model_dir,
            args.mode,
            n_episodes=episodes,
            batch_size=args.eval_batch_size,
            device=args.device,
            episode_length=max_episode_steps,
        )

    return train_and_evaluate(
        train_cmd, train_dir, n_ckpt, result, result_path, evaluate, args.delete_checkpoints, args.resume
    )


def main(argv: list[str] | None = None) -> int:
    return runner_main(build_parser, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
