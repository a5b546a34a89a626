"""What the benchmark-script tests share: the repository paths and one way to run a script offline."""

import json
import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
BENCH = REPO_ROOT / "benchmarks"


def bench_env(**extra: str) -> dict:
    """Offline, headless, and this checkout's package first (the scripts import `lerobot_tcfmp.benchmarking`
    and the runners' tcfmp-train inherits it); `extra` adds or overrides variables."""
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled", MUJOCO_GL="egl")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT / "src"), os.environ.get("PYTHONPATH")) if p)
    env.update(extra)
    return env


def run_script(cmd: list, timeout: int, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run `cmd` from the repository root with `bench_env()` (or `env`), output captured."""
    cmd = [str(c) for c in cmd]
    return subprocess.run(cmd, cwd=REPO_ROOT, env=env or bench_env(), capture_output=True, text=True, timeout=timeout)


def run_sweep(**env: str) -> subprocess.CompletedProcess:
    """benchmarks/sweep.sh with `env` on top of `bench_env()`; it must exit 0."""
    proc = run_script(["bash", BENCH / "sweep.sh"], timeout=60, env=bench_env(**env))
    assert proc.returncode == 0, proc.stderr
    return proc


def run_checked(cmd: list, timeout: int = 600) -> None:
    """`run_script(cmd)`, which must exit 0 (the assertion shows the end of its output)."""
    proc = run_script(cmd, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"


def quick_comparison_checkpoint(tmp_path: Path, method: str) -> str:
    """The last checkpoint of a `pusht_comparison.py --quick` state run of `method` (4 training steps) in
    `tmp_path`: what the single-checkpoint benchmarks' end-to-end tests roll out."""
    out = tmp_path / "results"
    run_checked(
        [sys.executable, BENCH / "pusht_comparison.py", "--method", method, "--mode", "state", "--seed", "0", "--quick",
         "--out", out, "--data-root", tmp_path / "data", "--work-dir", tmp_path / "work"],
        timeout=600,
    )  # fmt: skip
    run = json.loads(next((out / "pusht" / "state" / method).glob("*.json")).read_text())
    return run["checkpoints"][-1]["path"]


# `lerobot-rollout` (LeRobot 0.7) driving PushT's sim robot at its control rate, bounded runs, no return move.
SIM_PUSHT_ROLLOUT = (
    "lerobot-rollout",
    "--strategy.type=base",
    "--robot.type=sim",
    "--robot.env.type=pusht",
    "--fps=10",
    "--return_to_initial_position=false",
    "--play_sounds=false",
)
