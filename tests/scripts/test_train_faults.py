"""tcfmp-train on data with a NaN action frame: it stops at step 1, names the frames, writes no checkpoint."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from lerobot.datasets.lerobot_dataset import LeRobotDataset

REPO = Path(__file__).resolve().parents[2]
TINY = [
    "--policy.down_dims=[32,64]",
    "--policy.n_groups=8",
    "--policy.time_embed_dim=32",
    "--policy.num_inference_steps=2",
]


def _dataset_with_a_nan_action(root: Path) -> None:
    """Two 12-frame episodes (state, 16-D env state, action); episode 1 frame 6 has a NaN action.
    The converters refuse such data, so it is written with LeRobot directly."""
    features = {
        "observation.state": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        "observation.environment_state": {"dtype": "float32", "shape": (16,), "names": [f"k{i}" for i in range(16)]},
        "action": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
    }
    dataset = LeRobotDataset.create(repo_id="local/nan", fps=10, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for episode in range(2):
        for t in range(12):
            action = rng.uniform(0, 512, 2).astype(np.float32)
            if (episode, t) == (1, 6):
                action[0] = np.nan
            dataset.add_frame(
                {
                    "observation.state": rng.uniform(0, 512, 2).astype(np.float32),
                    "observation.environment_state": rng.uniform(0, 512, 16).astype(np.float32),
                    "action": action,
                    "task": "push",
                }
            )
        dataset.save_episode()
    dataset.finalize()


def test_non_finite_loss_stops_training_without_a_checkpoint(tmp_path):
    data, out = tmp_path / "data", tmp_path / "train"
    _dataset_with_a_nan_action(data)
    env = dict(
        os.environ, PYTHONPATH=str(REPO / "src"), HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled"
    )
    cmd = [
        sys.executable,
        "-m",
        "lerobot_tcfmp.scripts.train",
        "--config_path=configs/pusht_state_cpu.json",
        "--dataset.repo_id=local/nan",
        f"--dataset.root={data}",
        f"--output_dir={out}",
        "--steps=4",
        "--save_freq=1",
        "--log_freq=1",
        "--batch_size=4",
        "--policy.instruction=push",
        *TINY,
    ]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0, proc.stderr[-3000:]
    assert "FloatingPointError: Non-finite loss (nan) at step 1" in proc.stderr, proc.stderr[-3000:]
    assert "episode" in proc.stderr.split("Non-finite loss")[-1]  # the windows of the batch are named
    assert not (out / "checkpoints").exists()
