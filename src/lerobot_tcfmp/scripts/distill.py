"""`tcfmp-distill`: a few-pass TC-FMP student from a trained teacher, with tcfmp-train and lerobot-train's flags.

    tcfmp-distill --teacher=outputs/pusht_main_state/train/checkpoints/last/pretrained_model \
        --output_dir=outputs/pusht_student [--steps=2000] [--policy.num_inference_steps=1] \
        [--policy.distill_teacher_steps=2 --policy.distill_teacher_time_grid=jump:0.9] [any tcfmp-train flag]

The student is a normal `tcfmp` checkpoint initialised from the teacher's weights, its config recording how it
samples (`num_inference_steps` unguided Euler steps, `guidance_scale=1`, `distill_teacher`): lerobot-eval,
lerobot-rollout and the hub take it unchanged. Training is `tcfmp-train` on the teacher's own training data and
config (`<teacher>/train_config.json`) with the loss `TCFMPModel.distillation_loss`: from the same noise and
observation, the student's chunk regresses the teacher's guided one. Progress and ETA are tcfmp-train's log lines;
checkpoints every `--save_freq` steps (default: a quarter of the steps). An existing output folder is never
overwritten; a stopped run continues from its last checkpoint with

    tcfmp-distill --output_dir=outputs/pusht_student --resume=true

(tcfmp-train's `--resume=true` on `<output_dir>/checkpoints/last`: weights, optimiser, scheduler, RNG and data order,
so it ends as the run that never stopped would have).
"""

import sys
from pathlib import Path

DEFAULTS = {  # the student's recipe unless a flag says otherwise
    "--steps": "2000",
    "--policy.num_inference_steps": "1",
    "--policy.solver": "euler",
    "--policy.time_grid": "uniform",
    "--policy.optimizer_lr": "1e-4",
    "--policy.scheduler_warmup_steps": "100",
    "--log_freq": "200",
}


def _flag_value(argv: list[str], name: str) -> str | None:
    """The value of the last `--name=value` of `argv` (LeRobot's flag form), else None."""
    values = [a.split("=", 1)[1] for a in argv if a.startswith(name + "=")]
    return values[-1] if values else None


def resume_args(argv: list[str]) -> list[str]:
    """tcfmp-train's arguments to continue a stopped `tcfmp-distill --output_dir=DIR` run from its last checkpoint."""
    output_dir = _flag_value(argv, "--output_dir")
    if not output_dir:
        raise SystemExit("tcfmp-distill --resume=true needs --output_dir=DIR, the stopped run's output folder.")
    config = Path(output_dir) / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    if not config.is_file():
        raise SystemExit(
            f"--output_dir={output_dir} holds no checkpoint to resume ({config} is missing): the run stopped before "
            "its first --save_freq step. Remove the folder and start again."
        )
    if _flag_value(argv, "--teacher"):
        raise SystemExit("--resume=true takes the teacher from the stopped run's config: leave out --teacher.")
    rest = [a for a in argv if not a.startswith(("--output_dir=", "--resume="))]
    return [f"--config_path={config}", "--resume=true", f"--output_dir={output_dir}", *rest]


def train_args(argv: list[str]) -> list[str]:
    """tcfmp-train's arguments for `tcfmp-distill argv` (SystemExit with the fix for bad input)."""
    if (_flag_value(argv, "--resume") or "false").lower() == "true":
        return resume_args(argv)
    teacher = _flag_value(argv, "--teacher")
    output_dir = _flag_value(argv, "--output_dir")
    if not teacher or not output_dir:
        raise SystemExit(
            "tcfmp-distill needs --teacher=<the teacher's pretrained_model folder> and --output_dir=DIR (flags as "
            "--name=value)."
        )
    teacher_dir = Path(teacher).resolve()
    for name in ("config.json", "train_config.json", "model.safetensors"):
        if not (teacher_dir / name).is_file():
            raise SystemExit(
                f"--teacher={teacher} holds no {name}: pass a checkpoint's `pretrained_model` folder written by "
                "tcfmp-train or lerobot-train (e.g. .../checkpoints/last/pretrained_model)."
            )
    if Path(output_dir).exists():
        raise SystemExit(
            f"--output_dir={output_dir} exists: continue that run with --resume=true, or remove it or pass a new "
            "one (a run is never overwritten)."
        )
    rest = [a for a in argv if not a.startswith(("--teacher=", "--output_dir="))]
    steps = _flag_value(rest, "--steps") or DEFAULTS["--steps"]
    defaults = [f"{k}={v}" for k, v in DEFAULTS.items() if _flag_value(rest, k) is None]
    if _flag_value(rest, "--save_freq") is None:
        defaults.append(f"--save_freq={max(1, int(steps) // 4)}")
    return [
        f"--config_path={teacher_dir / 'train_config.json'}",
        f"--policy.path={teacher_dir}",
        f"--policy.distill_teacher={teacher_dir}",
        "--policy.guidance_scale=1",
        "--resume=false",  # a teacher that was itself resumed records resume=true
        f"--output_dir={output_dir}",
        "--job_name=tcfmp_distill",
        *defaults,
        *rest,
    ]


def main() -> None:
    from lerobot_tcfmp.scripts import train

    args = train_args(sys.argv[1:])
    print("tcfmp-distill: tcfmp-train " + " ".join(args), file=sys.stderr)  # before tcfmp-train sets up logging
    sys.argv = [sys.argv[0], *args]
    train.main()


if __name__ == "__main__":
    main()
