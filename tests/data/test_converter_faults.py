"""Faults during conversion: interrupted writes (SIGINT, SIGTERM, errors), stale partial roots, NaN
source frames, and `--verify`, the completeness check the main job runs on an existing dataset."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tcfmp.data import insertion_demos, pusht_converter
from lerobot_tcfmp.data.atomic import partial_root
from lerobot_tcfmp.data.pusht_converter import check_converted, convert_pusht, main
from lerobot_tcfmp.data.pusht_source import PushTZarr

SRC = Path(__file__).resolve().parents[2] / "src"
STATE_FLAGS = ["--no-images", "--environment-state", "--no-progress"]
KILLED_EPISODES = 40  # enough that the conversion is still writing when the signal arrives


def _start_conversion(root: Path, log: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(SRC), HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1")
    cmd = [sys.executable, "-m", "lerobot_tcfmp.data.pusht_converter", "--root", str(root),
           "--episodes", str(KILLED_EPISODES), *STATE_FLAGS]
    # A shell that starts jobs in the background (nohup, a queue runner) ignores SIGINT, and an ignored
    # signal stays ignored across exec; restore the default so the child gets Ctrl-C as a terminal gives it.
    return subprocess.Popen(cmd, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_first_episode(proc: subprocess.Popen, root: Path, log: Path, timeout: float = 120.0) -> None:
    """Until the partial root holds a data parquet file (the first episode is being written)."""
    deadline = time.monotonic() + timeout
    while not list((partial_root(root) / "data").rglob("*.parquet")):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"the conversion never started writing (rc {proc.poll()}):\n"
                                 f"{log.read_text()[-3000:]}")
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

    real_write = pusht_converter._write_episode
    monkeypatch.setattr(pusht_converter, "_write_episode", failing_write)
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


# ---- tcfmp-generate-insertion ---------------------------------------------------------------------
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
        frames = [{"state": np.zeros(36, np.float32), "action": action if t == 3 else np.zeros(18, np.float32),
                   "images": {}} for t in range(5)]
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
