"""LeRobot 0.7's `lerobot-rollout` drives TC-FMP on its sim robot (`--robot.type=sim --robot.env.type=pusht`),
synchronously and with Real-Time Chunking, the instruction coming from `--task` (the instruction guard sees
it); the checkpoints are tiny,
untrained image policies (what is tested is the deployment path, not the policy's skill).

The sim robot names PushT's camera `observation.images.image`; a policy trained on the converted PushT data
(`observation.image`, as lerobot-eval's PushT env names it) needs `--rename_map`, which the README shows."""

import json
import subprocess
from pathlib import Path

import pytest
from benchmark_helpers import SIM_PUSHT_ROLLOUT, bench_env

from lerobot_tcfmp import compat

from policy_helpers import tiny_image_checkpoint

pytestmark = pytest.mark.skipif(not compat.CHUNK_INFERENCE, reason="lerobot-rollout is LeRobot 0.7's")

TASK = "Push the T-shaped block onto the T-shaped target."
RENAME = '--rename_map={"observation.images.image": "observation.image"}'


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> dict[int, Path]:
    root = tmp_path_factory.mktemp("rollout_ckpt")
    found = {s: tiny_image_checkpoint(root / f"h_o{s}", s) for s in (1, 2)}
    found["known"] = tiny_image_checkpoint(root / "known", 1, known_instructions=[TASK])
    return found


def rollout(checkpoint: Path, *flags: str, duration: int = 4) -> subprocess.CompletedProcess:
    cmd = [*SIM_PUSHT_ROLLOUT, f"--policy.path={checkpoint}", "--device=cpu", f"--duration={duration}", *flags]
    return subprocess.run(cmd, env=bench_env(), capture_output=True, text=True, timeout=300)


NO_TEXT = "TC-FMP got no instruction"


def test_sync_rollout_on_the_sim_robot_with_the_instruction_from_task(checkpoints):
    proc = rollout(checkpoints[1], RENAME, f"--task={TASK}")
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    assert "Rollout finished" in log and NO_TEXT not in log  # the text reached the policy
    assert json.loads((checkpoints[1] / "config.json").read_text())["instruction"] is None
    # Without --task the policy samples with the null text and says so.
    untold = rollout(checkpoints[1], RENAME, duration=2)
    assert untold.returncode == 0 and NO_TEXT in untold.stdout + untold.stderr


def test_task_reaches_the_policy_and_the_guard_names_an_unrelated_one(checkpoints):
    unrelated = "Bake a chocolate cake."
    proc = rollout(checkpoints["known"], RENAME, f"--task={unrelated}", duration=2)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    assert f"Instruction {unrelated!r} is unlike every instruction" in log and f"nearest is {TASK!r}" in log
    paraphrase = "Move the T block so it lies on the T-shaped target."
    quiet = rollout(checkpoints["known"], RENAME, f"--task={paraphrase}", duration=2)
    assert quiet.returncode == 0 and "is unlike every instruction" not in quiet.stdout + quiet.stderr


def test_rtc_rollout_on_the_sim_robot(checkpoints):
    proc = rollout(
        checkpoints[1],
        RENAME,
        f"--task={TASK}",
        "--inference.type=rtc",
        "--inference.rtc.execution_horizon=8",
        "--inference.queue_threshold=8",
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    assert "RTC inference thread" in log and "Rollout finished" in log and NO_TEXT not in log


def test_rtc_refuses_observation_history_with_the_fix(checkpoints):
    proc = rollout(checkpoints[2], RENAME, f"--task={TASK}", "--inference.type=rtc", duration=2)
    assert proc.returncode != 0
    assert "n_obs_steps=2" in proc.stderr and "--inference.type=sync" in proc.stderr, proc.stderr[-3000:]


def test_a_camera_the_policy_names_otherwise_needs_the_rename_map(checkpoints):
    proc = rollout(checkpoints[1], f"--task={TASK}", duration=2)
    assert proc.returncode != 0 and "--rename_map" in proc.stdout + proc.stderr, proc.stderr[-3000:]


def test_the_rollout_benchmark_records_the_cadence_summary(checkpoints, tmp_path):
    """benchmarks/rollout_sim.py runs lerobot-rollout on the sim robot and writes its cadence numbers."""
    out = tmp_path / "rollout.json"
    cmd = ["python", str(Path(__file__).resolve().parents[2] / "benchmarks" / "rollout_sim.py"),
           "--checkpoint", str(checkpoints[1]), "--task", TASK, "--duration", "3", "--out", str(out)]  # fmt: skip
    proc = subprocess.run(cmd, env=bench_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    r = json.loads(out.read_text())
    assert r["exit_status"] == 0 and r["effective_hz"] > 0 and r["budget_ms"] == 100.0
    assert 0 <= r["ticks_over_budget"] <= r["ticks_judged"] and r["steps"]["infer"]["calls"] > 0
    assert f"--task={TASK}" in r["command"] and "--inference.type=sync" in r["command"]
