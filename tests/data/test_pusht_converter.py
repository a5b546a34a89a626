"""PushT zarr -> LeRobotDataset v3 converter, checked against the shared zarr and gym-pusht itself; its CLI;
and its faults: interrupted writes (SIGINT, SIGTERM, errors), stale partial roots, NaN source frames, and
`--verify`, the completeness check the main job runs on an existing dataset."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_tcfmp.data import pusht_converter
from lerobot_tcfmp.data.pusht_converter import (
    DEFAULT_INSTRUCTION,
    DEFAULT_REPO_ID,
    check_converted,
    convert_pusht,
)
from lerobot_tcfmp.data.pusht_keypoints import keypoints_from_state
from lerobot_tcfmp.data.pusht_source import (
    MOVED_GOAL_ZARR_NAME,
    PUSHT_DIR_ENV_VAR,
    STANDARD_ZARR_NAME,
    PushTZarr,
    pusht_data_dir,
)
from lerobot_tcfmp.files import partial_root
from lerobot_tcfmp.scripts.convert_pusht import main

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


# ---- faults and --verify --------------------------------------------------------------------------
SRC = Path(__file__).resolve().parents[2] / "src"


STATE_FLAGS = ["--no-images", "--environment-state", "--no-progress"]


KILLED_EPISODES = 40  # enough that the conversion is still writing when the signal arrives


def _start_conversion(root: Path, log: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(SRC), HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1")
    cmd = [
        sys.executable,
        "-m",
        "lerobot_tcfmp.scripts.convert_pusht",
        "--root",
        str(root),
        "--episodes",
        str(KILLED_EPISODES),
        *STATE_FLAGS,
    ]
    # A shell that starts jobs in the background (nohup, a queue runner) ignores SIGINT, and an ignored
    # signal stays ignored across exec; restore the default so the child gets Ctrl-C as a terminal gives it.
    return subprocess.Popen(
        cmd,
        env=env,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for_first_episode(proc: subprocess.Popen, root: Path, log: Path, timeout: float = 120.0) -> None:
    """Until the partial root holds a data parquet file (the first episode is being written)."""
    deadline = time.monotonic() + timeout
    while not list((partial_root(root) / "data").rglob("*.parquet")):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"the conversion never started writing (rc {proc.poll()}):\n{log.read_text()[-3000:]}")
        time.sleep(0.02)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_conversion_killed_mid_write_leaves_no_root_and_rerun_is_complete(tmp_path, sig):
    root, log = tmp_path / "data", tmp_path / "convert.log"
    proc = _start_conversion(root, log)
    _wait_for_first_episode(proc, root, log)
    proc.send_signal(sig)
    proc.wait(timeout=120)
    assert proc.returncode != 0, f"the conversion finished before the signal arrived:\n{log.read_text()[-2000:]}"
    # Nothing a rerun or the main job would accept: no root, no half-written sibling left behind.
    assert not root.exists(), sorted(p.name for p in tmp_path.iterdir())
    assert not partial_root(root).exists()
    assert check_converted(root, num_episodes=KILLED_EPISODES, images=False, environment_state=True)
    # The rerun (same command) does not trip over leftovers and writes the full dataset.
    assert main(["--root", str(root), "--episodes", str(KILLED_EPISODES), *STATE_FLAGS]) == 0
    assert check_converted(root, num_episodes=KILLED_EPISODES, images=False, environment_state=True) == []
    dataset = LeRobotDataset("local/pusht", root=root)
    assert dataset.meta.total_episodes == KILLED_EPISODES
    assert dataset.meta.total_frames == PushTZarr().episode_ends[KILLED_EPISODES - 1]


def test_stale_partial_root_of_a_killed_run_is_replaced(tmp_path):
    root = tmp_path / "data"
    stale = partial_root(root)
    (stale / "data").mkdir(parents=True)
    (stale / "data" / "file-000.parquet").write_bytes(b"PAR1 no footer")
    convert_pusht(root, num_episodes=2, images=False, progress=False)
    assert not stale.exists()
    assert check_converted(root, num_episodes=2, images=False) == []


def test_error_mid_write_leaves_no_root(tmp_path, monkeypatch):
    calls = []

    def failing_write(dataset, episode, instruction, environment_state):
        calls.append(episode.index)
        if len(calls) == 2:
            raise OSError("disk full")
        real_write(dataset, episode, instruction, environment_state)

    real_write = pusht_converter.write_episode
    monkeypatch.setattr(pusht_converter, "write_episode", failing_write)
    root = tmp_path / "data"
    with pytest.raises(OSError, match="disk full"):
        convert_pusht(root, num_episodes=3, images=False, progress=False)
    assert not root.exists() and not partial_root(root).exists()


def test_nan_source_frame_is_refused_with_episode_and_frame(tmp_path, monkeypatch):
    class NaNAction(PushTZarr):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.action = self.action.copy()
            self.action[self.episode_bounds(2)[0] + 7, 1] = np.nan

    monkeypatch.setattr(pusht_converter, "PushTZarr", NaNAction)
    root = tmp_path / "data"
    with pytest.raises(ValueError, match=r"episode 2, frame 7: `data/action` is not finite"):
        convert_pusht(root, num_episodes=3, images=False, progress=False)
    assert not root.exists() and not partial_root(root).exists()
    convert_pusht(root, num_episodes=2, images=False, progress=False)  # episodes before it are fine


def test_verify_accepts_only_a_complete_conversion_with_these_settings(tmp_path):
    root = tmp_path / "data"
    assert main(["--root", str(root), "--episodes", "3", *STATE_FLAGS]) == 0
    assert main(["--verify", "--root", str(root), "--episodes", "3", *STATE_FLAGS]) == 0
    # Other settings than the ones it was written with: fewer episodes than asked, other features.
    assert main(["--verify", "--root", str(root), "--episodes", "4", *STATE_FLAGS]) == 1
    assert main(["--verify", "--root", str(root), "--episodes", "3", "--no-images"]) == 1
    assert main(["--verify", "--root", str(tmp_path / "nothing"), "--episodes", "3", *STATE_FLAGS]) == 1
    # What an interrupted in-place write (before this fix) left: a truncated parquet file.
    data_file = next((root / "data").rglob("*.parquet"))
    data_file.write_bytes(data_file.read_bytes()[:-100])
    problems = check_converted(root, num_episodes=3, images=False, environment_state=True)
    assert problems and "unreadable" in problems[0]
    assert main(["--verify", "--root", str(root), "--episodes", "3", *STATE_FLAGS]) == 1


def test_verify_rejects_a_dataset_that_claims_fewer_episodes(tmp_path):
    """`finalize()` in a `finally` used to leave a valid-looking root with the episodes done so far."""
    root = tmp_path / "data"
    convert_pusht(root, num_episodes=2, images=False, environment_state=True, progress=False)
    problems = check_converted(root, num_episodes=5, images=False, environment_state=True)
    assert problems and "expected the first 5" in problems[0]


def test_main_job_rebuilds_an_incomplete_dataset(repo_root):
    script = (repo_root / "examples" / "pusht_main.sh").read_text()
    check = script.index('tcfmp-convert-pusht --verify --root "$DATA"')
    assert check < script.index('rm -rf "$DATA"') < script.index('tcfmp-convert-pusht --root "$DATA"')
    assert "meta/info.json" not in script  # the old, insufficient completeness test


def test_cli_ships_a_paraphrase_table_with_the_dataset(tmp_path, source):
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"paraphrases": {"go": ["go now", "move"], "other task": ["x"]}}))
    root = tmp_path / "ds"
    assert main(["--root", str(root), "--episodes", "1", "--no-images", "--instruction", "go",
                 "--paraphrases", str(table), "--no-progress"]) == 0  # fmt: skip
    shipped = json.loads((root / "meta" / "instruction_paraphrases.json").read_text())
    assert shipped["paraphrases"] == {"go": ["go now", "move"], "other task": ["x"]}


def test_cli_refuses_a_table_for_other_tasks_before_converting(tmp_path, capsys, source):
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"paraphrases": {"open the door": ["open it"]}}))
    with pytest.raises(SystemExit) as exit_info:
        main(["--root", str(tmp_path / "ds"), "--episodes", "1", "--no-images", "--paraphrases", str(table)])
    assert exit_info.value.code == 2
    assert "none of the training instructions" in capsys.readouterr().err
    assert not (tmp_path / "ds").exists()
