"""End to end through LeRobot's own CLIs: record 3 demos, lerobot-train a tiny TC-FMP for 2
steps, then lerobot-eval it on `--env.type=bimanual_insertion` (CPU, offline); with a camera, and
state-only (the 36-D agent_pos as the only input)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_tcfmp import compat
from lerobot_tcfmp.scripts.generate_insertion import main as generate_main

pytestmark = pytest.mark.lerobot_cli  # also run under LeRobot 0.6.1 in CI

BIN = Path(sys.executable).parent


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled", MUJOCO_GL="egl")
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        pytest.fail(f"{cmd[0]} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}")
    return proc


def _lerobot_train(tmp_path: Path, data: Path, repo_id: str, *policy_flags: str) -> Path:
    """lerobot-train a tiny TC-FMP (widths 16/32) for 2 steps on `data`; returns the output folder."""
    train_dir = tmp_path / "train"
    _run(
        [
            str(BIN / "lerobot-train"),
            f"--dataset.repo_id={repo_id}",
            f"--dataset.root={data}",
            "--policy.type=tcfmp",
            "--policy.down_dims=[16,32]",
            "--policy.n_groups=4",
            "--policy.time_embed_dim=16",
            *policy_flags,
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--steps=2",
            "--batch_size=2",
            "--save_freq=2",
            "--log_freq=1",
            "--num_workers=0",
            compat.disable_tracking_flag(),
            f"--output_dir={train_dir}",
        ],
        cwd=tmp_path,
    )
    return train_dir


def test_train_then_lerobot_eval(tmp_path):
    if shutil.which("lerobot-train", path=str(BIN)) is None:
        pytest.fail(f"lerobot-train not found next to {sys.executable}")
    data = tmp_path / "demos"
    generate_main(
        [
            "--root",
            str(data),
            "--repo-id",
            "local/insertion_e2e",
            "--episodes",
            "3",
            "--noise",
            "low",
            "--images",
            "--cameras",
            "front",
            "--image-size",
            "32",
            "--no-progress",
        ]
    )
    train_dir = _lerobot_train(tmp_path, data, "local/insertion_e2e", "--policy.crop_shape=[28,28]")
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    assert (ckpt / "model.safetensors").is_file()
    eval_dir = tmp_path / "eval"
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={ckpt}",
            "--policy.device=cpu",
            "--env.type=bimanual_insertion",
            "--env.noise=low",
            "--env.cameras=[front]",
            "--env.observation_width=32",
            "--env.observation_height=32",
            "--env.episode_length=20",
            "--eval.n_episodes=2",
            "--eval.batch_size=1",
            f"--output_dir={eval_dir}",
        ],
        cwd=tmp_path,
    )
    info = json.loads((eval_dir / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 2
    assert 0.0 <= overall["pc_success"] <= 100.0
    assert -2.0 * 20 <= overall["avg_sum_reward"] <= 100.0
    assert all(Path(p).is_file() for p in overall["video_paths"])


def test_state_only_train_then_lerobot_eval(tmp_path):
    """A state-only TC-FMP (no camera, no environment state) through lerobot-train and lerobot-eval."""
    data = tmp_path / "demos"
    generate_main(
        [
            "--root",
            str(data),
            "--repo-id",
            "local/insertion_state",
            "--episodes",
            "2",
            "--noise",
            "low",
            "--max-steps",
            "300",
            "--no-progress",
        ]
    )
    train_dir = _lerobot_train(
        tmp_path,
        data,
        "local/insertion_state",
        "--policy.crop_shape=null",
        "--policy.n_obs_steps=4",
        "--policy.horizon=16",
        "--policy.n_action_steps=8",
        "--policy.drop_n_last_frames=5",
    )
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    saved = json.loads((ckpt / "config.json").read_text())
    assert list(saved["input_features"]) == ["observation.state"]
    assert saved["input_features"]["observation.state"]["shape"] == [36]
    eval_dir = tmp_path / "eval"
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={ckpt}",
            "--policy.device=cpu",
            "--env.type=bimanual_insertion",
            "--env.noise=low",
            "--env.obs_type=state",
            "--env.episode_length=20",
            "--eval.n_episodes=2",
            *compat.eval_batch_flags(has_image=False, n_episodes=2, batch_size=2),
            "--eval.use_async_envs=false",
            f"--output_dir={eval_dir}",
        ],
        cwd=tmp_path,
    )
    overall = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 2 and overall["pc_success"] == 0.0  # 20 steps cannot seat the adapter
    assert -2.0 * 20 <= overall["avg_sum_reward"] <= 0.0
