"""Run a checkpoint under LeRobot 0.7's `lerobot-rollout` on the sim robot and record its cadence summary.

The sim robot (`--robot.type=sim --robot.env.type=<env>`) drives a LeRobot env as a robot would: cameras and
`observation.state` only, a fixed control rate. The run's end-of-rollout summary (LeRobot's `CycleTimer`: the
effective rate, ticks over the per-tick budget, each loop step's mean and worst time) is parsed into
`--out` (written atomically) with the command, the exit status and the machine. The sim robot reports no task
success: quality is lerobot-eval's.

    python benchmarks/rollout_sim.py --checkpoint <run>/train/checkpoints/last/pretrained_model \
        --task "Push the T-shaped gray block to goal zone in green." \
        --out benchmarks/results/image_recipe/rollout/seed0.json
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from lerobot_tcfmp.benchmarking.provenance import git_info, machine_info
from lerobot_tcfmp.files import write_json_atomic

CADENCE_RE = re.compile(r"effective cadence: ([0-9.]+) Hz")
OVER_RE = re.compile(r"over the ([0-9.]+) ms work budget: (\d+)/(\d+) .*work mean ([0-9.]+) ms, worst ([0-9.]+) ms")
STEP_RE = re.compile(r"^\s+(\w+)\s+mean\s+([0-9.]+) ms · worst\s+([0-9.]+) ms · .* (\d+) calls")
PUSHT_RENAME = '{"observation.images.image": "observation.image"}'


def parse_summary(text: str) -> dict:
    """The numbers of LeRobot's cadence summary in `text` (empty dict without one)."""
    out: dict = {}
    if m := CADENCE_RE.search(text):
        out["effective_hz"] = float(m.group(1))
    if m := OVER_RE.search(text):
        out.update(
            budget_ms=float(m.group(1)),
            ticks_over_budget=int(m.group(2)),
            ticks_judged=int(m.group(3)),
            work_mean_ms=float(m.group(4)),
            work_worst_ms=float(m.group(5)),
        )
    steps = {}
    for line in text.splitlines():
        if m := STEP_RE.match(line):
            steps[m.group(1)] = {"mean_ms": float(m.group(2)), "worst_ms": float(m.group(3)), "calls": int(m.group(4))}
    if steps:
        out["steps"] = steps
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0],
        epilog="Any other `--name=value` flag goes to lerobot-rollout unchanged (e.g. --inference.queue_threshold=8).",
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="a pretrained_model folder")
    p.add_argument("--env", default="pusht", help="--robot.env.type")
    p.add_argument("--fps", type=int, default=10)
    p.add_argument("--duration", type=float, default=30.0, help="seconds")
    p.add_argument("--task", default="", help="the instruction (--task)")
    p.add_argument("--rename-map", default=None, help=f"--rename_map (default for pusht: {PUSHT_RENAME})")
    p.add_argument("--inference", default="sync", help="--inference.type")
    p.add_argument("--label", default="", help="free text recorded with the result (what the checkpoint is)")
    p.add_argument("--out", type=Path, required=True)
    return p


def rollout_command(args: argparse.Namespace, extra: list[str]) -> list[str]:
    """lerobot-rollout's command line for `args`; `extra` (LeRobot's `--name=value` flags) is appended unchanged."""
    bad = [a for a in extra if not (a.startswith("--") and "=" in a)]
    if bad:
        raise SystemExit(f"{bad[0]!r}: flags passed on to lerobot-rollout must be written --name=value.")
    exe = shutil.which("lerobot-rollout") or str(Path(sys.executable).parent / "lerobot-rollout")
    rename = args.rename_map if args.rename_map is not None else (PUSHT_RENAME if args.env == "pusht" else "")
    return [
        exe,
        "--strategy.type=base",
        "--robot.type=sim",
        f"--robot.env.type={args.env}",
        f"--fps={args.fps}",
        f"--policy.path={args.checkpoint}",
        "--device=cpu",
        f"--duration={args.duration:g}",
        f"--task={args.task}",
        f"--inference.type={args.inference}",
        "--return_to_initial_position=false",
        *([f"--rename_map={rename}"] if rename else []),
        *extra,
    ]


def main(argv: list[str] | None = None) -> int:
    args, extra = build_parser().parse_known_args(argv)
    cmd = rollout_command(args, extra)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.duration + 600)
        returncode, text = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as e:  # recorded, not lost
        returncode = "timeout"
        text = (e.stdout or b"").decode(errors="replace") + (e.stderr or b"").decode(errors="replace")
    summary = parse_summary(text)
    result = {
        "benchmark": "lerobot_rollout_sim",
        "label": args.label,
        "checkpoint": str(args.checkpoint),
        "command": ["lerobot-rollout", *cmd[1:]],
        "exit_status": returncode,
        "wall_s": time.perf_counter() - t0,
        **summary,
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    write_json_atomic(args.out, result)
    if returncode != 0 or not summary:
        sys.stderr.write(text[-4000:])
        print(f"lerobot-rollout exited {returncode}; {args.out} records it", file=sys.stderr)
        return 1
    infer = summary.get("steps", {}).get("infer", {}).get("mean_ms", "not reported")
    print(
        f"{args.out}: {summary.get('effective_hz')} Hz, {summary.get('ticks_over_budget')}/"
        f"{summary.get('ticks_judged')} ticks over budget, infer mean {infer} ms"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
