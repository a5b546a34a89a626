"""Rollout episodes as PushT demonstrations (filtered behaviour cloning): the recorder pairs each state with the
action taken from it and reproduces gym-pusht's own keypoint observation; written and merged after the
converted human demonstrations, every frame reads back as recorded."""

import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
import gymnasium as gym
import numpy as np
import pytest

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_tcfmp.data.pusht_converter import DEFAULT_INSTRUCTION as TASK, convert_pusht
from lerobot_tcfmp.data.pusht_keypoints import keypoints_from_state
from lerobot_tcfmp.data.pusht_rollout_demos import (
    PushTTrajectoryRecorder,
    demonstrations_task,
    merge_with_demonstrations,
    to_episode,
    write_rollout_dataset,
)


def _rollout(seed: int, steps: int):
    """A recorded gym-pusht episode (state observations) pushing towards the block, and its observations."""
    env = PushTTrajectoryRecorder(gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos"))
    obs, _ = env.reset(seed=seed)
    observations = [obs]
    for _ in range(steps):
        action = obs["environment_state"][:2].astype(np.float32)  # the block's first keypoint
        obs, *_ = env.step(action)
        observations.append(obs)
    env.close()
    return env.episodes[seed], observations


def test_each_state_is_paired_with_the_action_taken_from_it():
    rec, observations = _rollout(seed=5, steps=6)
    episode = to_episode(rec)
    assert len(episode) == 6 and episode.state.shape == (6, 5) and episode.action.shape == (6, 2)
    assert episode.index == 5 and not rec["success"]
    for t in range(6):
        # observation t (before action t) is what the policy saw when it chose action t
        np.testing.assert_allclose(episode.state[t, :2], observations[t]["agent_pos"], atol=1e-4)
        np.testing.assert_allclose(
            keypoints_from_state(episode.state[t : t + 1])[0], observations[t]["environment_state"], atol=1e-3
        )
        np.testing.assert_array_equal(episode.action[t], observations[t]["environment_state"][:2].astype(np.float32))


def test_rollouts_merge_after_the_demonstrations(tmp_path):
    demos = convert_pusht(tmp_path / "demos", num_episodes=2, images=False, environment_state=True, progress=False)
    episodes = [to_episode(_rollout(seed, steps)[0]) for seed, steps in ((1, 4), (2, 7))]
    rollouts = write_rollout_dataset(tmp_path / "rollouts", episodes, instruction=TASK)
    merged = LeRobotDataset("local/pusht_fbc", root=merge_with_demonstrations(demos, rollouts, tmp_path / "merged"))
    demo_ds = LeRobotDataset("local/pusht", root=demos)
    assert merged.meta.total_episodes == 4
    assert merged.meta.total_frames == demo_ds.meta.total_frames + 4 + 7
    frames = merged.hf_dataset.with_format("numpy")
    n_demo = demo_ds.meta.total_frames
    state = np.concatenate([e.state for e in episodes])
    np.testing.assert_allclose(np.stack(frames[OBS_STATE][n_demo:]), state[:, :2], atol=1e-6)
    np.testing.assert_allclose(np.stack(frames[ACTION][n_demo:]), np.concatenate([e.action for e in episodes]))
    np.testing.assert_allclose(np.stack(frames[OBS_ENV_STATE][n_demo:]), keypoints_from_state(state), atol=1e-5)
    demo_actions = np.stack(demo_ds.hf_dataset.with_format("numpy")[ACTION])
    np.testing.assert_allclose(np.stack(frames[ACTION][:n_demo]), demo_actions)
    assert list(merged.meta.tasks.index) == [TASK]  # one task: the demonstrations' instruction
    assert demonstrations_task(demos) == TASK


def test_no_successful_rollout_is_an_error_that_says_so(tmp_path):
    with pytest.raises(ValueError, match="succeeded in none"):
        write_rollout_dataset(tmp_path / "r", [], instruction=TASK)


def test_merge_refuses_demonstrations_without_keypoints(tmp_path):
    demos = convert_pusht(tmp_path / "demos", num_episodes=1, images=False, environment_state=False, progress=False)
    rollouts = write_rollout_dataset(tmp_path / "rollouts", [to_episode(_rollout(3, 3)[0])], instruction=TASK)
    with pytest.raises(ValueError, match="--environment-state"):
        merge_with_demonstrations(demos, rollouts, tmp_path / "merged")
    assert not (tmp_path / "merged").exists()
