"""Two-goal PushT through LeRobot's own CLIs, CPU, offline, no discovery flag: convert 2 episodes of each
goal's set, lerobot-train a tiny TC-FMP on the merged data (its instruction = each frame's task), then
`lerobot-eval --env.type=pusht_goal --env.goal=lower_right` writes eval_info.json.

The subprocesses inherit PYTHONPATH when one is set (a worktree whose sources are not the installed
editable ones); discovery is still LeRobot's own import of the installed `lerobot_policy_tcfmp`.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

NO_INSTRUCTION_WARNING = "TC-FMP got no instruction"


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled")
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}")
    return proc


def _bin(name: str) -> str:
    return str(Path(sys.executable).parent / name)


def test_lerobot_eval_on_the_moved_goal(tmp_path):
    data = tmp_path / "data"
    _run([_bin("tcfmp-convert-pusht"), "--two-goal", "--root", str(data), "--episodes", "2", "--no-images",
          "--environment-state", "--no-progress"], tmp_path)
    train_dir = tmp_path / "train"
    _run(
        [
            _bin("lerobot-train"),
            "--dataset.repo_id=local/pusht_two_goal",
            f"--dataset.root={data}",
            "--dataset.video_backend=pyav",
            "--policy.type=tcfmp",
            "--policy.down_dims=[16,32]",
            "--policy.n_groups=4",
            "--policy.time_embed_dim=16",
            "--policy.num_inference_steps=2",
            "--policy.push_to_hub=false",
            "--policy.device=cpu",
            "--steps=2",
            "--batch_size=4",
            "--save_freq=2",
            "--log_freq=1",
            "--num_workers=0",
            "--wandb.enable=false",
            f"--output_dir={train_dir}",
        ],
        tmp_path,
    )
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((ckpt / "config.json").read_text())
    assert config["type"] == "tcfmp" and config["instruction"] is None  # the text comes from data / env

    eval_dir = tmp_path / "eval"
    proc = _run(
        [
            _bin("lerobot-eval"),
            f"--policy.path={ckpt}",
            "--policy.device=cpu",
            "--env.type=pusht_goal",
            "--env.goal=lower_right",
            "--env.obs_type=environment_state_agent_pos",
            "--env.episode_length=16",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            f"--output_dir={eval_dir}",
        ],
        tmp_path,
    )
    # The env's task_description (the lower-right instruction) reached the policy as its task.
    assert NO_INSTRUCTION_WARNING not in proc.stdout + proc.stderr
    overall = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 1
    assert 0.0 <= overall["avg_max_reward"] <= 1.0 and 0.0 <= overall["pc_success"] <= 100.0
    assert all(Path(p).is_file() for p in overall["video_paths"])
