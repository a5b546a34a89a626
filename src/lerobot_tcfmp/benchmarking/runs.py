"""A benchmark run (`benchmarks/pusht_comparison.py`, `benchmarks/insertion_comparison.py`): its budget, its
`tcfmp-train` command and its result file.

One run = train with `tcfmp-train` into K evenly spaced checkpoints, evaluate every checkpoint, and write
one result file with the config, seed, machine, commit and per-checkpoint numbers:
`<name>.partial.json` from the end of training and after every evaluated checkpoint, `<name>.json`
(atomically) when all are. A run stopped during its evaluation (a session that ends, a crash) continues with
`--resume`: the same command finds its partial file and evaluates only the checkpoints it lacks.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.compat import disable_tracking_flag
from lerobot_tcfmp.files import write_json_atomic

logger = logging.getLogger("bench")

RESULT_SCHEMA_VERSION = 1
# The --quick budget both runners share (a smoke test of the pipeline, never a result); each adds its data
# size and episode length.
QUICK_COMMON = {
    "steps": 4,
    "checkpoints": 2,
    "eval_episodes": 2,
    "batch_size": 8,
    "down_dims": [16, 32],
    "diffusion_inference_steps": 2,
    "sfp_hidden_dims": [32, 32],
}


def run_budget(args, defaults: dict, quick: dict, default_checkpoints: int, default_episodes: int) -> dict:
    """The training and evaluation budget of a run: the flags given, else the `--quick` budget with
    --quick, else `defaults` (the task config's steps, batch size, widths) and the default checkpoints and
    episodes. Exits with the fix when --steps is not a multiple of --checkpoints or a diffusion-only flag
    is given to another method."""

    def pick(flag, key, default):
        return flag or (quick[key] if args.quick else default)

    budget = {
        "steps": pick(args.steps, "steps", defaults["steps"]),
        "checkpoints": pick(args.checkpoints, "checkpoints", default_checkpoints),
        "episodes": pick(args.episodes, "eval_episodes", default_episodes),
        "batch_size": pick(args.batch_size, "batch_size", defaults["batch_size"]),
        "down_dims": pick(args.down_dims, "down_dims", defaults["down_dims"]),
        "diffusion_inference_steps": args.diffusion_inference_steps,
    }
    if args.quick and args.method == "diffusion" and budget["diffusion_inference_steps"] is None:
        budget["diffusion_inference_steps"] = quick["diffusion_inference_steps"]
    if args.method != "diffusion" and args.diffusion_inference_steps is not None:
        raise SystemExit("--diffusion-inference-steps applies to --method=diffusion only")
    if budget["checkpoints"] < 1 or budget["steps"] % budget["checkpoints"] != 0:
        raise SystemExit(
            f"--steps ({budget['steps']}) must be a positive multiple of --checkpoints ({budget['checkpoints']})"
        )
    return budget


def budget_flags(budget: dict, seed: int, device: str) -> list[str]:
    """The tcfmp-train flags of a run's budget: steps, K evenly spaced checkpoints, batch, seed, device."""
    steps = budget["steps"]
    return [
        f"--steps={steps}",
        f"--save_freq={steps // budget['checkpoints']}",
        f"--batch_size={budget['batch_size']}",
        f"--seed={seed}",
        f"--log_freq={max(1, steps // 20)}",
        f"--policy.device={device}",
        disable_tracking_flag(),
    ]


def result_header(args, benchmark: str, script: str, budget: dict) -> dict:
    """The fields every result file starts with: what ran, at which budget, by which command."""
    return {
        "schema_version": RESULT_SCHEMA_VERSION,
        "benchmark": benchmark,
        "method": args.method,
        "seed": args.seed,
        "quick": args.quick,
        "steps": budget["steps"],
        "batch_size": budget["batch_size"],
        "n_checkpoints": budget["checkpoints"],
        "save_freq": budget["steps"] // budget["checkpoints"],
        "down_dims": list(budget["down_dims"]),
        "diffusion_inference_steps": budget["diffusion_inference_steps"],
        "device": args.device,
        "command": ["python", script, *args.argv],
    }


def run_name(seed: int) -> str:
    """`seed<S>_<host>_<UTC timestamp>`: the stem of a run's result file and training folder."""
    host = socket.gethostname().split(".")[0]
    return f"seed{seed}_{host}_{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}"


def tcfmp_train_command() -> list[str]:
    """`tcfmp-train` of this interpreter's environment (the module itself if the script is not installed)."""
    script = Path(sys.executable).parent / "tcfmp-train"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "lerobot_tcfmp.scripts.train"]


def dims_flag(dims: list[int]) -> str:
    return "[" + ",".join(str(d) for d in dims) + "]"


def horizon_flags(horizons: dict[str, int]) -> list[str]:
    return [f"--policy.{k}={horizons[k]}" for k in ("horizon", "n_action_steps", "n_obs_steps")]


# LeRobot's DiffusionConfig maps VISUAL, STATE and ACTION only; its normaliser leaves a feature type without
# an entry un-normalised (IDENTITY), so `observation.environment_state` (PushT's keypoints in pixels, 0-512;
# the insertion state's wrench, up to ~160 N) would reach its U-Net raw (it did in the runs before commit
# 0da642b). Every method here gets ENV min/max, as TC-FMP, FMP and SFP do (RecedingHorizonConfig).
DIFFUSION_NORMALIZATION = {"VISUAL": "MEAN_STD", "STATE": "MIN_MAX", "ENV": "MIN_MAX", "ACTION": "MIN_MAX"}
# as a flag: a YAML flow mapping, which draccus parses ("key: value", the space is needed)
DIFFUSION_NORMALIZATION_FLAG = "{" + ", ".join(f"{k}: {v}" for k, v in DIFFUSION_NORMALIZATION.items()) + "}"


def policy_flags(
    method: str,
    config_path: Path,
    down_dims: list[int],
    horizons: dict[str, int],
    diffusion_inference_steps: int | None,
    sfp_hidden_dims: list[int],
    *,
    crop_shape: list[int] | None,
    instruction: str | None,
    sfp_start_from_state: bool = True,
) -> list[str]:
    """`tcfmp-train` policy flags of one benchmark method (everything except data, budget and output).

    tcfmp_p*: the TC-FMP config at `config_path` with `down_dims`, the instruction `instruction` (None:
    the dataset's task strings); fmp: the same without text; sfp: policy type `sfp` with `horizons`
    and `sfp_hidden_dims`; diffusion: LeRobot's `diffusion` with `horizons`, `down_dims`, GroupNorm from
    scratch, `observation.environment_state` min/max-normalised (`DIFFUSION_NORMALIZATION`), and DDIM in
    `diffusion_inference_steps` steps if given (DDPM-100 otherwise).
    """
    crop = f"--policy.crop_shape={dims_flag(crop_shape) if crop_shape else 'null'}"
    if method == "sfp":
        return [
            "--policy.type=sfp",
            "--policy.push_to_hub=false",
            *horizon_flags(horizons),
            f"--policy.hidden_dims={dims_flag(sfp_hidden_dims)}",
            "--dataset.video_backend=pyav",
            crop,
            *([] if sfp_start_from_state else ["--policy.start_from_state=false"]),
        ]
    if method.startswith("tcfmp_") or method == "fmp":
        flags = [f"--config_path={config_path}", f"--policy.down_dims={dims_flag(down_dims)}"]
        if method == "fmp":
            return [*flags, "--policy.use_text=false", "--policy.cfg_drop_prob=0", "--policy.instruction=null"]
        return [*flags, f"--policy.instruction={instruction}" if instruction else "--policy.instruction=null"]
    if method == "diffusion":
        flags = [
            "--policy.type=diffusion",
            "--policy.push_to_hub=false",
            f"--policy.normalization_mapping={DIFFUSION_NORMALIZATION_FLAG}",
            *horizon_flags(horizons),
            "--policy.pretrained_backbone_weights=null",
            "--policy.use_group_norm=true",
            "--policy.use_separate_rgb_encoder_per_camera=false",
            f"--policy.down_dims={dims_flag(down_dims)}",
            "--dataset.video_backend=pyav",
            crop,
        ]
        if diffusion_inference_steps is not None:
            # DDIM shares DDPM's forward (noising) process and beta schedule: training is unchanged,
            # only sampling takes `diffusion_inference_steps` steps instead of 100.
            flags += ["--policy.noise_scheduler_type=DDIM", f"--policy.num_inference_steps={diffusion_inference_steps}"]
        return flags
    raise ValueError(f"unknown benchmark method {method!r}")


def count_parameters(model_dir: Path) -> int:
    """Number of weights in a checkpoint's model.safetensors (buffers included)."""
    from safetensors import safe_open

    with safe_open(str(model_dir / "model.safetensors"), framework="pt") as f:
        return sum(math.prod(f.get_slice(k).get_shape()) for k in f.keys())


def list_checkpoints(train_dir: Path) -> list[tuple[int, Path]]:
    """The complete checkpoints (step, pretrained_model folder) of a tcfmp-train run, by step; [] if none."""
    ckpt_root = train_dir / "checkpoints"
    if not ckpt_root.is_dir():  # no training run there (yet, or deleted)
        return []
    out = []
    for d in sorted(ckpt_root.iterdir()):
        if d.name.isdigit() and (d / "pretrained_model" / "config.json").is_file():
            out.append((int(d.name), d / "pretrained_model"))
    return sorted(out)


# The fields of a run's own result (what the runner sets before training) that may differ between a run and
# its continuation (`--resume`): the command line (which has `--resume`) and the start time. Every other field
# (budget, data, evaluation, ...) and the training flags must match.
NOT_RESUME_KEYS = ("command", "created_utc")


def train_command_key(flags: list[str]) -> list[str]:
    """A run's tcfmp-train flags without the ones naming its folder (`--output_dir`, `--job_name`)."""
    return [f for f in flags if not f.startswith(("--output_dir=", "--job_name="))]


def find_resumable(result: dict, result_path: Path, train_flags: list[str], n_checkpoints: int) -> Path | None:
    """The newest `<seed S>_*.partial.json` beside `result_path` left by a run of the same benchmark, budget,
    evaluation and training flags as `result` whose `n_checkpoints` checkpoints are all still on disk (None if
    there is none): the run `--resume` continues."""
    own = json.loads(json.dumps({k: v for k, v in result.items() if k not in NOT_RESUME_KEYS}))  # as stored
    candidates = sorted(  # newest first: by the UTC timestamp that ends the name
        result_path.parent.glob(f"seed{result['seed']}_*.partial.json"), key=lambda p: p.name.rsplit("_", 1)[-1]
    )[::-1]
    for path in candidates:
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            logger.warning("Not resuming from %s: unreadable (%s)", path, e)
            continue
        same = all(old.get(k) == v for k, v in own.items()) and train_command_key(
            old.get("train_command", [])[1:]
        ) == train_command_key(train_flags)
        if not same or "train_dir" not in old:
            logger.info("Not resuming from %s: another budget, evaluation or training command", path)
            continue
        old_dir = Path(old["train_dir"])
        n_found = len(list_checkpoints(old_dir))
        if n_found != n_checkpoints:
            logger.warning(
                "Not resuming from %s: %d of its %d checkpoints are in %s (deleted, or results copied from another "
                "machine); delete that partial file once it is of no use",
                path, n_found, n_checkpoints, old_dir / "checkpoints",
            )  # fmt: skip
            continue
        return path
    return None


def _evaluate_all(
    checkpoints: list[tuple[int, Path]],
    result: dict,
    partial_path: Path,
    evaluate: Callable[[Path], dict],
) -> None:
    """Evaluate each checkpoint `result["checkpoints"]` lacks, writing `partial_path` after each."""
    done = {c["step"] for c in result["checkpoints"]}
    for step, model_dir in checkpoints:
        if step in done:
            continue
        logger.info("Evaluating checkpoint %d/%d (step %d)", len(result["checkpoints"]) + 1, len(checkpoints), step)
        result["checkpoints"].append({"step": step, "path": str(model_dir), **evaluate(model_dir)})
        result["checkpoints"].sort(key=lambda c: c["step"])
        write_json_atomic(partial_path, result)


def _checkpoints_of(train_dir: Path, n_checkpoints: int) -> list[tuple[int, Path]]:
    checkpoints = list_checkpoints(train_dir)
    if len(checkpoints) != n_checkpoints:
        found = [s for s, _ in checkpoints]
        raise RuntimeError(f"expected {n_checkpoints} checkpoints in {train_dir}, found {found}")
    return checkpoints


def train_and_evaluate(
    train_cmd: list[str],
    train_dir: Path,
    n_checkpoints: int,
    result: dict,
    result_path: Path,
    evaluate: Callable[[Path], dict],
    delete_checkpoints: bool = False,
    resume: bool = False,
) -> Path:
    """Train with `train_cmd` (a tcfmp-train command writing into `train_dir`), then evaluate each of its
    `n_checkpoints` checkpoints with `evaluate(pretrained_model_dir) -> numbers`.

    `result` holds the run's own fields; this adds the policy config, parameter count, optimiser and
    scheduler (from the last checkpoint), train command and folder, machine, commit, wall times and the
    per-checkpoint numbers, writing `<stem>.partial.json` once trained and after every checkpoint, and
    `result_path` (with `complete: true`) at the end. Returns the result file's path.

    With `resume`, a partial file of the same run (`find_resumable`) is continued instead: no training, only
    the checkpoints it lacks are evaluated, into its own result file; `resumed` in the result lists when, on
    which machine and at which commit each continuation ran. Without such a file, the run starts afresh.
    """
    device = result.get("device", "cpu")
    n_prefix = len(tcfmp_train_command())
    previous = find_resumable(result, result_path, train_cmd[n_prefix:], n_checkpoints) if resume else None
    if previous is not None:
        result = json.loads(previous.read_text())
        result_path = previous.with_name(previous.name.removesuffix(".partial.json") + ".json")
        partial_path = previous
        train_dir = Path(result["train_dir"])
        checkpoints = _checkpoints_of(train_dir, n_checkpoints)
        logger.info(
            "Resuming %s: %d of %d checkpoints evaluated; training skipped",
            previous, len(result["checkpoints"]), n_checkpoints,
        )  # fmt: skip
        result.setdefault("resumed", []).append(
            {
                "utc": datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ"),
                "machine": machine_info(device),
                "git": git_info(),
                "checkpoints_done": [c["step"] for c in result["checkpoints"]],
            }
        )
    else:
        if resume:
            logger.info("Nothing to resume beside %s: training afresh", result_path)
        logger.info("Training: %s", " ".join(train_cmd))
        t0 = time.perf_counter()
        subprocess.run(train_cmd, check=True, cwd=REPO_ROOT)
        train_s = time.perf_counter() - t0
        checkpoints = _checkpoints_of(train_dir, n_checkpoints)
        last_model = checkpoints[-1][1]
        train_config = json.loads((last_model / "train_config.json").read_text())
        result.update(
            {
                "complete": False,
                "policy_config": json.loads((last_model / "config.json").read_text()),
                "params": count_parameters(last_model),
                "optimizer": train_config.get("optimizer"),
                "scheduler": train_config.get("scheduler"),
                "train_command": ["tcfmp-train", *train_cmd[n_prefix:]],
                "train_dir": str(train_dir),
                "machine": machine_info(device),
                "git": git_info(),
                "train_wall_s": train_s,
                "checkpoints": [],
            }
        )
        partial_path = result_path.with_name(result_path.stem + ".partial.json")
        write_json_atomic(partial_path, result)  # a run stopped from here on can be resumed
    _evaluate_all(checkpoints, result, partial_path, evaluate)
    result["complete"] = True
    result["eval_wall_s"] = sum(c["eval_s"] for c in result["checkpoints"])
    write_json_atomic(result_path, result)
    partial_path.unlink(missing_ok=True)
    logger.info("Wrote %s", result_path)
    if delete_checkpoints:
        shutil.rmtree(train_dir / "checkpoints", ignore_errors=True)
        logger.info("Deleted %s", train_dir / "checkpoints")
    return result_path


def add_resume_flag(parser) -> None:
    """`--resume` of a benchmark runner (`train_and_evaluate(resume=...)`)."""
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the newest unfinished run (<name>.partial.json) of this method, seed, budget and "
        "evaluation: evaluate only the checkpoints it lacks, no training; without one, run afresh",
    )


def runner_main(build_parser: Callable, run: Callable, argv: list[str] | None = None) -> int:
    """A runner's `main`: log to stderr, parse `argv`, keep it in `args.argv` (recorded in the result), run."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    run(args)
    return 0
