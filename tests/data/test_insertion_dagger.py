"""Expert-labelled insertion rollouts (DAgger): each recorded observation is the one the policy saw before the
step, each label the expert's action for that same state; written and merged after the demonstrations, every
frame reads back as recorded."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id)
import gymnasium as gym
import numpy as np
import pytest

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_tcfmp.data.insertion_dagger import ExpertLabelRecorder, write_labelled_dataset
from lerobot_tcfmp.data.insertion_demos import generate
from lerobot_tcfmp.data.merge import merge_two_datasets
from lerobot_tcfmp.envs import BIMANUAL_INSERTION_ID
from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert
from lerobot_tcfmp.envs.bimanual_insertion.prompts import P1

# A "policy" that pushes both grippers down and sideways: it leaves the expert's path, as a drifting policy does.
DRIFT = np.tile(np.r_[1.0, 0, 0, 1, 0, 0, 0.004, 0.002, -0.003], 2).astype(np.float32)


def _labelled(seed: int, steps: int):
    env = ExpertLabelRecorder(gym.make(BIMANUAL_INSERTION_ID, obs_type="state", noise="low"))
    twin, expert = gym.make(BIMANUAL_INSERTION_ID, obs_type="state", noise="low"), InsertionExpert()
    obs, _ = env.reset(seed=seed)
    twin_obs, _ = twin.reset(seed=seed)
    expected = []
    for _ in range(steps):
        expected.append((twin_obs["agent_pos"], expert.act(twin.unwrapped)))  # the expert on the same state
        env.step(DRIFT)
        twin_obs, *_ = twin.step(DRIFT)
    return env.episodes[seed], expected


def test_each_observation_is_labelled_with_the_experts_action_for_that_state():
    rec, expected = _labelled(seed=4, steps=12)
    assert len(rec["states"]) == len(rec["labels"]) == 12 and not rec["success"] and rec["failure"] is None
    for (state, label), (want_state, want_label) in zip(zip(rec["states"], rec["labels"]), expected, strict=True):
        np.testing.assert_array_equal(state, want_state)
        np.testing.assert_allclose(label, want_label, rtol=1e-6, atol=1e-7)
    # The labels are the expert's corrections, not the policy's drift.
    assert not np.allclose(np.stack(rec["labels"]), DRIFT)


def test_labelled_frames_merge_after_the_demonstrations_and_read_back(tmp_path):
    demos = generate(tmp_path / "demos", "local/demos", episodes=1, noise="low", instruction="P1", progress=False)
    rec, _ = _labelled(seed=9, steps=7)
    labelled = write_labelled_dataset(tmp_path / "labelled", [dict(rec, seed=9)], task=P1)
    merged_root = merge_two_datasets(demos["root"], labelled, tmp_path / "merged", repo_id="local/m", feature_hint="x")
    merged = LeRobotDataset("local/m", root=merged_root)
    n_demo = demos["frames"]
    assert merged.meta.total_episodes == 2 and merged.meta.total_frames == n_demo + 7
    for t in range(7):
        frame = merged[n_demo + t]
        np.testing.assert_allclose(frame[OBS_STATE].numpy(), rec["states"][t], atol=1e-6)
        np.testing.assert_allclose(frame[ACTION].numpy(), rec["labels"][t], atol=1e-6)
        assert frame["task"] == P1


def test_nothing_to_write_is_an_error_that_says_so(tmp_path):
    with pytest.raises(ValueError, match="no labelled frames"):
        write_labelled_dataset(tmp_path / "x", [{"seed": 1, "states": [], "labels": []}], task=P1)
    assert not (tmp_path / "x").exists()
