"""PushT comparison runner (TC-FMP paper, Table I): train one method, evaluate all its checkpoints.

One call = one (method, mode, seed) run:
1. convert the offline PushT demonstrations once per mode into a cache (`<data-root>/<mode>`; all 206
   episodes; state = `--no-images --environment-state`, image = 96 x 96 frames + agent position);
2. train with `tcfmp-train` (lerobot-train's flags; K evenly spaced checkpoints, `--save_freq=steps/K`);
3. evaluate EVERY checkpoint in gym-pusht with LeRobot's eval code (`benchmarks/pusht_eval.py`), same
   seeds (100000, 100001, ...) for every method;
4. write `<out>/pusht/<mode>/<method>/seed<S>_<host>_<UTC timestamp>.json` atomically; while the
   checkpoints are evaluated, `<same name>.partial.json` holds the numbers so far.

Methods (same data, steps, batch size, seed and eval seeds for all):
- tcfmp_p1 .. tcfmp_p4: TC-FMP with the paper's prompt P1..P4 (text, CFG w = 3, Heun, config's steps);
- fmp: the same network without text (`use_text=false`, `cfg_drop_prob=0`), the same sampler (solver and
  steps of the mode's config; the 4000-step results of session 2 ran FMP with Euler-3 against TC-FMP's
  Heun-3, a confound this removes);
- sfp: Streaming Flow Policy (policy type `sfp` of this package): same observations, horizons, image
  encoder and optimiser preset; its velocity network is a FiLM MLP over one action (`SFP_HIDDEN_DIMS`),
  so "the same widths" does not apply: the result file records its parameter count;
- diffusion: LeRobot's built-in diffusion policy, classic PushT recipe, the same U-Net widths.

    python benchmarks/pusht_comparison.py --method tcfmp_p1 --mode state --seed 0
    python benchmarks/pusht_comparison.py --method diffusion --mode state --seed 0 \
        --diffusion-inference-steps 10
    python benchmarks/pusht_comparison.py --method fmp --mode state --seed 0 --quick --out /tmp/res
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import platform
import shutil
import socket
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("WANDB_MODE", "disabled")
os.environ.setdefault("TQDM_DISABLE", "1")  # per-step rollout bars would drown the log; progress is logged

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lerobot_tcfmp.data.atomic import write_json_atomic  # noqa: E402
from pusht_eval import (  # noqa: E402
    EVAL_BATCH_SIZE,
    EVAL_START_SEED,
    OBS_TYPES,
    PUSHT_EPISODE_LENGTH,
    evaluate_checkpoint,
)

logger = logging.getLogger("pusht_comparison")

REPO_ROOT = Path(__file__).resolve().parents[1]
PROMPTS = {
    "tcfmp_p1": "Push the block to goal zone.",
    "tcfmp_p2": "Push the gray block to goal zone.",
    "tcfmp_p3": "Push the gray block to goal zone in green.",
    "tcfmp_p4": "Push the T-shaped gray block to goal zone in green.",
}
METHODS = (*PROMPTS, "fmp", "sfp", "diffusion")
SFP_HIDDEN_DIMS = [512, 512, 512]
MODE_CONFIGS = {
    "state": REPO_ROOT / "configs/pusht_state_cpu.json",
    "image": REPO_ROOT / "configs/pusht_image.json",
}
CONVERT_FLAGS = {"state": ["--no-images", "--environment-state"], "image": []}
PUSHT_EPISODES = 206
RESULT_SCHEMA_VERSION = 1
DEFAULT_CHECKPOINTS = 10
DEFAULT_EVAL_EPISODES = 50

# --quick: a smoke test of the whole pipeline, never a result.
QUICK = {"episodes_converted": 3, "steps": 4, "checkpoints": 2, "eval_episodes": 2, "batch_size": 8,
         "down_dims": [16, 32], "diffusion_inference_steps": 2, "max_episode_steps": 50,
         "sfp_hidden_dims": [32, 32]}


def mode_defaults(mode: str) -> dict:
    """Widths, batch size and steps of the mode's TC-FMP config: the budget every method gets."""
    cfg = json.loads(MODE_CONFIGS[mode].read_text())
    return {"down_dims": list(cfg["policy"]["down_dims"]), "batch_size": int(cfg["batch_size"]),
            "steps": int(cfg["steps"])}


def tcfmp_train_command() -> list[str]:
    """`tcfmp-train` of this interpreter's environment (the module itself if the script is not installed)."""
    script = Path(sys.executable).parent / "tcfmp-train"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "lerobot_tcfmp.scripts.train"]


def dims_flag(dims: list[int]) -> str:
    return "[" + ",".join(str(d) for d in dims) + "]"


def method_flags(
    method: str, mode: str, down_dims: list[int], diffusion_inference_steps: int | None,
    sfp_hidden_dims: list[int] = SFP_HIDDEN_DIMS,
) -> list[str]:
    """`tcfmp-train` policy flags of a method (everything except data, budget and output)."""
    crop = ["--policy.crop_shape=[84,84]"] if mode == "image" else ["--policy.crop_shape=null"]
    if method == "sfp":
        return ["--policy.type=sfp", "--policy.push_to_hub=false", "--policy.horizon=16",
                "--policy.n_action_steps=8", "--policy.n_obs_steps=2",
                f"--policy.hidden_dims={dims_flag(sfp_hidden_dims)}", "--dataset.video_backend=pyav", *crop]
    if method in PROMPTS or method == "fmp":
        flags = [f"--config_path={MODE_CONFIGS[mode]}", f"--policy.down_dims={dims_flag(down_dims)}"]
        if method == "fmp":
            flags += ["--policy.use_text=false", "--policy.cfg_drop_prob=0",
                      "--policy.instruction=null"]
        else:
            flags += [f"--policy.instruction={PROMPTS[method]}"]
        return flags
    if method == "diffusion":
        flags = [
            "--policy.type=diffusion", "--policy.push_to_hub=false",
            "--policy.horizon=16", "--policy.n_action_steps=8", "--policy.n_obs_steps=2",
            "--policy.pretrained_backbone_weights=null", "--policy.use_group_norm=true",
            "--policy.use_separate_rgb_encoder_per_camera=false",
            f"--policy.down_dims={dims_flag(down_dims)}",
            "--dataset.video_backend=pyav",
        ]
        flags += crop
        if diffusion_inference_steps is not None:
            # DDIM shares DDPM's forward (noising) process and beta schedule: training is unchanged,
            # only sampling takes `diffusion_inference_steps` steps instead of 100.
            flags += ["--policy.noise_scheduler_type=DDIM",
                      f"--policy.num_inference_steps={diffusion_inference_steps}"]
        return flags
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")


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
    cmd = [sys.executable, "-m", "lerobot_tcfmp.data.pusht_converter", "--root", str(tmp), "--no-progress",
           *CONVERT_FLAGS[mode]]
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


def machine_info(device: str) -> dict:
    import torch

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {"hostname": socket.gethostname(), "cpu_model": cpu, "cpu_cores": os.cpu_count(),
            "torch": torch.__version__, "python": platform.python_version(), "device": device}
    if hasattr(os, "sched_getaffinity"):
        info["cpu_cores_usable"] = len(os.sched_getaffinity(0))
    if device.startswith("cuda") and torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(0)
    return info


def git_info() -> dict:
    def _git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, check=True)
        except (OSError, subprocess.CalledProcessError):
            return None
        return out.stdout.strip()

    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def count_parameters(model_dir: Path) -> int:
    """Number of weights in a checkpoint's model.safetensors (buffers included)."""
    from safetensors import safe_open

    with safe_open(str(model_dir / "model.safetensors"), framework="pt") as f:
        return sum(math.prod(f.get_slice(k).get_shape()) for k in f.keys())


def list_checkpoints(train_dir: Path) -> list[tuple[int, Path]]:
    ckpt_root = train_dir / "checkpoints"
    out = []
    for d in sorted(ckpt_root.iterdir()):
        if d.name.isdigit() and (d / "pretrained_model" / "config.json").is_file():
            out.append((int(d.name), d / "pretrained_model"))
    return sorted(out)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", required=True, choices=METHODS)
    p.add_argument("--mode", required=True, choices=sorted(OBS_TYPES))
    p.add_argument("--seed", required=True, type=int, help="training seed (eval seeds are fixed)")
    p.add_argument("--steps", type=int, default=None, help="training steps (default: the mode's config)")
    p.add_argument("--checkpoints", type=int, default=None, help="evenly spaced checkpoints (default 10)")
    p.add_argument("--episodes", type=int, default=None, help="eval episodes per checkpoint (default 50)")
    p.add_argument("--batch-size", type=int, default=None, help="training batch (default: the mode's config)")
    p.add_argument("--down-dims", type=int, nargs="+", default=None,
                   help="U-Net widths for every method (default: the mode's TC-FMP config)")
    p.add_argument("--diffusion-inference-steps", type=int, default=None,
                   help="diffusion only: sample with DDIM in N steps instead of DDPM-100")
    p.add_argument("--eval-batch-size", type=int, default=EVAL_BATCH_SIZE, help="parallel envs (default 10)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--quick", action="store_true", help=f"smoke-test budget {QUICK}; result flagged quick")
    p.add_argument("--data-root", type=Path, default=REPO_ROOT / "outputs/bench_data",
                   help="cache of converted datasets, one folder per mode (default outputs/bench_data)")
    p.add_argument("--zarr", type=Path, default=None, help="PushT zarr store (default: the shared copy)")
    p.add_argument("--work-dir", type=Path, default=None,
                   help="training runs go here (default outputs/bench_runs; with --quick <out>/_work)")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    p.add_argument("--delete-checkpoints", action="store_true",
                   help="delete the run's checkpoints once they are evaluated (kept by default)")
    return p


def run(args: argparse.Namespace) -> Path:
    defaults = mode_defaults(args.mode)
    quick = args.quick
    steps = args.steps or (QUICK["steps"] if quick else defaults["steps"])
    n_ckpt = args.checkpoints or (QUICK["checkpoints"] if quick else DEFAULT_CHECKPOINTS)
    episodes = args.episodes or (QUICK["eval_episodes"] if quick else DEFAULT_EVAL_EPISODES)
    batch_size = args.batch_size or (QUICK["batch_size"] if quick else defaults["batch_size"])
    down_dims = args.down_dims or (QUICK["down_dims"] if quick else defaults["down_dims"])
    diff_steps = args.diffusion_inference_steps
    if quick and args.method == "diffusion" and diff_steps is None:
        diff_steps = QUICK["diffusion_inference_steps"]
    if args.method != "diffusion" and args.diffusion_inference_steps is not None:
        raise SystemExit("--diffusion-inference-steps applies to --method=diffusion only")
    if n_ckpt < 1 or steps % n_ckpt != 0:
        raise SystemExit(f"--steps ({steps}) must be a positive multiple of --checkpoints ({n_ckpt})")
    n_converted = QUICK["episodes_converted"] if quick else None
    max_episode_steps = QUICK["max_episode_steps"] if quick else PUSHT_EPISODE_LENGTH

    host = socket.gethostname().split(".")[0]
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    run_name = f"seed{args.seed}_{host}_{stamp}"
    result_path = args.out / "pusht" / args.mode / args.method / f"{run_name}.json"
    partial_path = result_path.with_name(f"{run_name}.partial.json")
    work_dir = args.work_dir or (args.out / "_work" if quick else REPO_ROOT / "outputs/bench_runs")
    train_dir = (work_dir / args.mode / args.method / run_name).resolve()

    dataset_root = ensure_dataset(args.data_root, args.mode, n_converted, args.zarr)
    n_episodes_data = json.loads((dataset_root / "meta/info.json").read_text())["total_episodes"]

    save_freq = steps // n_ckpt
    train_cmd = [
        *tcfmp_train_command(),
        *method_flags(args.method, args.mode, down_dims, diff_steps,
                      QUICK["sfp_hidden_dims"] if quick else SFP_HIDDEN_DIMS),
        "--dataset.repo_id=local/pusht", f"--dataset.root={dataset_root}",
        f"--output_dir={train_dir}", f"--job_name={args.method}_{args.mode}_seed{args.seed}",
        f"--steps={steps}", f"--save_freq={save_freq}", f"--batch_size={batch_size}", f"--seed={args.seed}",
        f"--log_freq={max(1, steps // 20)}", f"--policy.device={args.device}", "--wandb.enable=false",
    ]
    logger.info("Training %s (%s, seed %d): %s", args.method, args.mode, args.seed, " ".join(train_cmd))
    t0 = time.perf_counter()
    subprocess.run(train_cmd, check=True, cwd=REPO_ROOT)
    train_s = time.perf_counter() - t0
    checkpoints = list_checkpoints(train_dir)
    if len(checkpoints) != n_ckpt:
        found = [s for s, _ in checkpoints]
        raise RuntimeError(f"expected {n_ckpt} checkpoints in {train_dir}, found {found}")
    last_model = checkpoints[-1][1]
    train_config = json.loads((last_model / "train_config.json").read_text())

    result = {
        "schema_version": RESULT_SCHEMA_VERSION,
        "benchmark": "pusht_comparison",
        "method": args.method,
        "mode": args.mode,
        "seed": args.seed,
        "quick": quick,
        "complete": False,
        "steps": steps,
        "batch_size": batch_size,
        "n_checkpoints": n_ckpt,
        "save_freq": save_freq,
        "down_dims": list(down_dims),
        "instruction": PROMPTS.get(args.method),
        "diffusion_inference_steps": diff_steps,
        "policy_config": json.loads((last_model / "config.json").read_text()),
        "params": count_parameters(last_model),
        "optimizer": train_config.get("optimizer"),
        "scheduler": train_config.get("scheduler"),
        "train_command": ["tcfmp-train", *train_cmd[len(tcfmp_train_command()):]],
        "command": ["python", "benchmarks/pusht_comparison.py", *args.argv],
        "machine": machine_info(args.device),
        "git": git_info(),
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
        "train_wall_s": train_s,
        "checkpoints": [],
        "created_utc": stamp,
    }
    for step, model_dir in checkpoints:
        logger.info("Evaluating checkpoint %d/%d (step %d)", len(result["checkpoints"]) + 1, n_ckpt, step)
        numbers = evaluate_checkpoint(model_dir, args.mode, n_episodes=episodes,
                                      batch_size=args.eval_batch_size, device=args.device,
                                      episode_length=max_episode_steps)
        result["checkpoints"].append({"step": step, "path": str(model_dir), **numbers})
        write_json_atomic(partial_path, result)
    result["complete"] = True
    result["eval_wall_s"] = sum(c["eval_s"] for c in result["checkpoints"])
    write_json_atomic(result_path, result)
    partial_path.unlink(missing_ok=True)
    logger.info("Wrote %s", result_path)
    if args.delete_checkpoints:
        shutil.rmtree(train_dir / "checkpoints", ignore_errors=True)
        logger.info("Deleted %s", train_dir / "checkpoints")
    return result_path


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        force=True)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    run(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
