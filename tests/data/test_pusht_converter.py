"""PushT zarr -> LeRobotDataset v3 converter, checked against the shared zarr and gym-pusht itself."""

import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
import gymnasium as gym
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_tcfmp.data.pusht_converter import (
    DEFAULT_INSTRUCTION,
    DEFAULT_REPO_ID,
    convert_pusht,
    main,
)
from lerobot_tcfmp.data.pusht_keypoints import (
    keypoints_from_block_pose,
    keypoints_from_state,
    set_env_to_state,
)
from lerobot_tcfmp.data.pusht_source import (
    MOVED_GOAL_ZARR_NAME,
    PUSHT_DIR_ENV_VAR,
    STANDARD_ZARR_NAME,
    PushTZarr,
    pusht_data_dir,
    repo_root,
)

NUM_EPISODES = 3


@pytest.fixture(scope="module")
def source():
    return PushTZarr()


@pytest.fixture(scope="module")
def converted(tmp_path_factory, source):
    """First 3 episodes with images and environment state, read back offline."""
    root = tmp_path_factory.mktemp("pusht") / "ds"
    convert_pusht(root, num_episodes=NUM_EPISODES, environment_state=True, progress=False)
    return LeRobotDataset(DEFAULT_REPO_ID, root=root)


def _column(dataset, key):
    return np.stack([np.asarray(v) for v in dataset.hf_dataset[key]])


def test_default_data_dir_is_shared_folder(monkeypatch):
    monkeypatch.delenv(PUSHT_DIR_ENV_VAR, raising=False)
    assert pusht_data_dir() == (repo_root().parent / "shared" / "data" / "pusht").resolve()
    assert (pusht_data_dir() / STANDARD_ZARR_NAME).is_dir()


def test_source_reads_the_standard_set(source):
    assert source.num_episodes == 206
    assert source.num_frames == 25650
    assert source.image_shape == (96, 96, 3)
    lengths = source.episode_lengths
    assert lengths.min() == 49 and lengths.max() == 246 and lengths.sum() == 25650


def test_episode_boundaries(converted, source):
    meta = converted.meta
    assert meta.total_episodes == NUM_EPISODES
    ends = source.episode_ends[:NUM_EPISODES]
    assert meta.total_frames == len(converted) == ends[-1]
    np.testing.assert_array_equal(meta.episodes["length"], source.episode_lengths[:NUM_EPISODES])
    np.testing.assert_array_equal(meta.episodes["dataset_from_index"], source.episode_starts[:NUM_EPISODES])
    np.testing.assert_array_equal(meta.episodes["dataset_to_index"], ends)
    expected_episode = np.repeat(np.arange(NUM_EPISODES), source.episode_lengths[:NUM_EPISODES])
    np.testing.assert_array_equal(_column(converted, "episode_index"), expected_episode)
    frame_index = np.concatenate([np.arange(n) for n in source.episode_lengths[:NUM_EPISODES]])
    np.testing.assert_array_equal(_column(converted, "frame_index"), frame_index)
    np.testing.assert_allclose(_column(converted, "timestamp"), frame_index / 10, atol=1e-6)


def test_state_action_and_environment_state_values(converted, source):
    n = converted.meta.total_frames
    assert set(converted.meta.features) >= {OBS_IMAGE, OBS_STATE, OBS_ENV_STATE, ACTION}
    np.testing.assert_array_equal(_column(converted, OBS_STATE), source.state[:n, :2])
    np.testing.assert_array_equal(_column(converted, ACTION), source.action[:n])
    env_state = _column(converted, OBS_ENV_STATE)
    assert env_state.shape == (n, 16)
    np.testing.assert_array_equal(env_state, keypoints_from_state(source.state[:n]))


def test_image_pixels(converted, source):
    for index in (0, 1, 160, 161, 300, converted.meta.total_frames - 1):
        image = converted[index][OBS_IMAGE]  # (C, H, W) float in [0, 1]
        assert image.shape == (3, 96, 96)
        pixels = np.rint(image.permute(1, 2, 0).numpy() * 255).astype(np.uint8)  # (H, W, C)
        np.testing.assert_array_equal(pixels, source.read_images(index, index + 1)[0])


def test_task_fps_and_stats(converted, source):
    meta = converted.meta
    assert meta.fps == 10
    assert list(meta.tasks.index) == [DEFAULT_INSTRUCTION]
    assert converted[5]["task"] == DEFAULT_INSTRUCTION
    for key in (OBS_IMAGE, OBS_STATE, OBS_ENV_STATE, ACTION):
        assert {"mean", "std", "min", "max"} <= set(meta.stats[key])
    n = meta.total_frames
    np.testing.assert_allclose(meta.stats[OBS_STATE]["mean"], source.state[:n, :2].mean(0), rtol=1e-4)
    np.testing.assert_allclose(meta.stats[ACTION]["max"], source.action[:n].max(0), rtol=1e-6)


def test_loads_with_delta_timestamps_for_training(converted, source):
    delta_timestamps = {
        OBS_IMAGE: [-0.1, 0.0],
        OBS_STATE: [-0.1, 0.0],
        ACTION: [i / 10 for i in range(16)],
    }
    dataset = LeRobotDataset(DEFAULT_REPO_ID, root=converted.root, delta_timestamps=delta_timestamps)
    end = int(source.episode_ends[0])  # 161
    item = dataset[end - 4]  # 4 frames before the end of episode 0: actions padded after that
    assert item[OBS_IMAGE].shape == (2, 3, 96, 96)
    np.testing.assert_array_equal(item[OBS_STATE].numpy(), source.state[end - 5 : end - 3, :2])
    np.testing.assert_array_equal(item[ACTION][:4].numpy(), source.action[end - 4 : end])
    np.testing.assert_array_equal(item["action_is_pad"].numpy(), np.arange(16) >= 4)
    first = dataset[end]  # first frame of episode 1: the previous observation is padded
    np.testing.assert_array_equal(first["observation.state_is_pad"].numpy(), [True, False])


def test_keypoints_equal_gym_pusht_observation_for_random_states():
    env = gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(0, 512, (100, 4)), rng.uniform(0, 2 * np.pi, 100)])
    expected = []
    for state in states:
        set_env_to_state(env, state)
        obs = env.unwrapped.get_obs()
        np.testing.assert_allclose(obs["agent_pos"], state[:2], atol=1e-9)
        expected.append(obs["environment_state"])
    np.testing.assert_allclose(keypoints_from_state(states), np.array(expected), atol=1e-4)
    np.testing.assert_allclose(keypoints_from_block_pose(states[:, 2:]), np.array(expected), atol=1e-9)
    env.close()


def test_keypoints_equal_observation_after_gym_pusht_reset():
    """Through gym-pusht's own reset path: whatever pose the env ends up in, we reproduce its obs."""
    env = gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos")
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        np.testing.assert_allclose(
            keypoints_from_block_pose(info["block_pose"]), obs["environment_state"], atol=1e-9
        )
    env.close()


def test_stored_states_set_into_gym_pusht_reproduce_images_and_keypoints(source):
    """The stored state is the pose gym-pusht draws: re-rendering it matches the stored frame."""
    env = gym.make("gym_pusht/PushT-v0", obs_type="pixels_agent_pos")
    env.reset(seed=0)
    for index in (0, 40, 170, 5000, 25649):
        state = source.state[index]
        set_env_to_state(env, state)
        rendered = env.unwrapped._render().astype(np.float64)  # (96, 96, 3) observation frame
        stored = source.read_images(index, index + 1)[0]
        assert np.abs(rendered - stored).mean() < 0.5
        observed = env.unwrapped.get_keypoints(env.unwrapped._block_shapes).reshape(16)
        np.testing.assert_allclose(keypoints_from_state(state), observed, atol=1e-4)
    env.close()


def test_cli_episodes_instruction_and_no_images(tmp_path, source):
    root = tmp_path / "ds"
    argv = ["--root", str(root), "--episodes", "2", "--no-images", "--instruction", "go", "--no-progress"]
    assert main(argv) == 0
    dataset = LeRobotDataset("local/pusht", root=root)
    assert dataset.meta.total_episodes == 2
    assert dataset.meta.total_frames == source.episode_ends[1]
    assert OBS_IMAGE not in dataset.meta.features and OBS_ENV_STATE not in dataset.meta.features
    assert list(dataset.meta.tasks.index) == ["go"]
    assert dataset[0]["task"] == "go"


@pytest.mark.parametrize("episodes", ["0", "207"])
def test_cli_rejects_out_of_range_episodes(tmp_path, capsys, episodes):
    with pytest.raises(SystemExit) as exit_info:
        main(["--root", str(tmp_path / "ds"), "--episodes", episodes, "--no-images"])
    assert exit_info.value.code == 2
    assert "--episodes" in capsys.readouterr().err
    assert not (tmp_path / "ds").exists()


def test_existing_root_is_a_clear_error(tmp_path, capsys):
    root = tmp_path / "ds"
    root.mkdir()
    (root / "keep.txt").write_text("x")
    with pytest.raises(FileExistsError, match="already exists"):
        convert_pusht(root, num_episodes=1, images=False)
    with pytest.raises(SystemExit) as exit_info:
        main(["--root", str(root), "--episodes", "1", "--no-images"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert str(root) in err and "already exists" in err and "--root" in err
    assert [p.name for p in root.iterdir()] == ["keep.txt"]


def test_missing_zarr_is_a_clear_error(tmp_path, capsys, monkeypatch):
    missing = tmp_path / "nowhere.zarr"
    with pytest.raises(SystemExit) as exit_info:
        main(["--root", str(tmp_path / "ds"), "--zarr", str(missing), "--no-images"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "--zarr" in err
    assert not (tmp_path / "ds").exists()

    monkeypatch.setenv(PUSHT_DIR_ENV_VAR, str(tmp_path / "no_data_here"))
    with pytest.raises(FileNotFoundError, match=PUSHT_DIR_ENV_VAR) as err_info:
        PushTZarr()
    assert str(tmp_path / "no_data_here" / STANDARD_ZARR_NAME) in str(err_info.value)


def test_moved_goal_store_via_env_var(tmp_path, monkeypatch):
    """TCFMP_PUSHT_DIR names the data folder; the moved-goal store has uint8 images."""
    monkeypatch.setenv(PUSHT_DIR_ENV_VAR, str(pusht_data_dir()))
    moved = PushTZarr(name=MOVED_GOAL_ZARR_NAME)
    assert moved.num_episodes == 151 and moved.num_frames == 24644
    root = tmp_path / "moved"
    convert_pusht(root, zarr_path=moved.path, num_episodes=1, instruction="goal lower right", progress=False)
    dataset = LeRobotDataset("local/pusht", root=root)
    end = int(moved.episode_ends[0])
    assert len(dataset) == end
    np.testing.assert_array_equal(_column(dataset, ACTION), moved.action[:end])
    pixels = np.rint(dataset[end - 1][OBS_IMAGE].permute(1, 2, 0).numpy() * 255).astype(np.uint8)
    np.testing.assert_array_equal(pixels, moved.read_images(end - 1, end)[0])
    assert dataset[0]["task"] == "goal lower right"
