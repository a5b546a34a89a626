"""tcfmp-generate-insertion: a generated dataset loads in LeRobot; an interrupted or NaN run leaves no
partial dataset and keeps the old one on --overwrite."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tcfmp.data import insertion_demos
from lerobot_tcfmp.scripts import generate_insertion
from lerobot_tcfmp.files import partial_root
from lerobot_tcfmp.envs.bimanual_insertion.prompts import P3
from lerobot_tcfmp.envs.bimanual_insertion.rotations import matrix_to_axis_angle, sixd_to_matrix


def test_generated_dataset_loads(tmp_path):
    root = tmp_path / "demos"
    generate_insertion.main(
        [
            "--root",
            str(root),
            "--repo-id",
            "local/test_insertion",
            "--episodes",
            "3",
            "--noise",
            "low",
            "--images",
            "--cameras",
            "front",
            "--image-size",
            "32",
            "--instruction",
            "P3",
            "--no-progress",
        ]
    )
    ds = LeRobotDataset("local/test_insertion", root=root)
    assert ds.num_episodes == 3
    item = ds[0]
    assert item["observation.state"].shape == (36,)
    assert item["action"].shape == (18,)
    assert item["observation.images.front"].shape == (3, 32, 32)
    assert item["task"] == P3
    # Stored actions are what the robot executes: every arm's dp and rotation within the env's per-step limits.
    actions = np.stack([ds[i]["action"].numpy() for i in range(len(ds))]).reshape(-1, 2, 9).astype(np.float64)
    assert np.linalg.norm(actions[:, :, 6:9], axis=-1).max() <= 0.03 + 1e-6
    angles = [np.linalg.norm(matrix_to_axis_angle(sixd_to_matrix(a[:6]))) for a in actions.reshape(-1, 9)]
    assert max(angles) <= 0.2 + 1e-5


def _fake_rollout(bad_episode: int | None = None, interrupt_at: int | None = None):
    """A rollout stand-in (no simulation): 5 successful frames per call."""
    calls = []

    def rollout(env, expert, seed, max_steps):
        calls.append(seed)
        if interrupt_at is not None and len(calls) == interrupt_at:
            raise KeyboardInterrupt
        action = np.zeros(18, dtype=np.float32)
        if bad_episode is not None and len(calls) == bad_episode + 1:
            action = action.copy()
            action[4] = np.inf
        frames = [
            {"state": np.zeros(36, np.float32), "action": action if t == 3 else np.zeros(18, np.float32), "images": {}}
            for t in range(5)
        ]
        return frames, True, None

    return rollout


def test_insertion_generator_interrupted_leaves_no_root(tmp_path, monkeypatch):
    monkeypatch.setattr(insertion_demos, "rollout", _fake_rollout(interrupt_at=3))
    root = tmp_path / "demos"
    with pytest.raises(KeyboardInterrupt):
        insertion_demos.generate(root, "local/t", episodes=4, progress=False)
    assert not root.exists() and not partial_root(root).exists()


def test_insertion_generator_refuses_nan_and_keeps_the_old_root_on_overwrite(tmp_path, monkeypatch):
    root = tmp_path / "demos"
    root.mkdir()
    (root / "keep.txt").write_text("previous dataset")
    monkeypatch.setattr(insertion_demos, "rollout", _fake_rollout(bad_episode=1))
    with pytest.raises(ValueError, match=r"seed 1\): episode 1, frame 3: `action` is not finite"):
        insertion_demos.generate(root, "local/t", episodes=3, overwrite=True, progress=False)
    assert (root / "keep.txt").read_text() == "previous dataset"  # replaced only by a complete dataset
    assert not partial_root(root).exists()
    monkeypatch.setattr(insertion_demos, "rollout", _fake_rollout())
    summary = insertion_demos.generate(root, "local/t", episodes=2, overwrite=True, progress=False)
    assert summary["kept"] == 2 and not (root / "keep.txt").exists()
    assert LeRobotDataset("local/t", root=root).meta.total_episodes == 2
