"""InMemoryWindows must give exactly what LeRobotDataset.__getitem__ gives for the same frame."""

import pytest
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tcfmp.data.in_memory_windows import InMemoryWindows
from lerobot_tcfmp.data.pusht_converter import convert_pusht


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "pusht3"
    convert_pusht(root, num_episodes=3, images=True, environment_state=True, progress=False)
    deltas = {
        "observation.state": [-0.1, 0.0],
        "observation.environment_state": [-0.1, 0.0],
        "observation.image": [-0.1, 0.0],
        "action": [i / 10 for i in range(-1, 15)],
    }
    return LeRobotDataset("local/pusht", root=root, delta_timestamps=deltas)


def test_windows_equal_lerobot_items(dataset):
    windows = InMemoryWindows(dataset, drop_n_last_frames=7)
    n = len(dataset)
    ends = dataset.meta.episodes["dataset_to_index"]
    starts = dataset.meta.episodes["dataset_from_index"]
    # episode starts (padding before), last frames (padding after) and random middles
    probe = sorted({0, 1, int(ends[0]) - 1, int(starts[1]), n - 1, *torch.randint(0, n, (10,)).tolist()})
    batch = windows.batch(torch.tensor(probe))
    for row, i in enumerate(probe):
        item = dataset[i]
        for key in ["observation.state", "observation.environment_state", "action", "observation.image"]:
            assert torch.equal(batch[key][row], item[key]), (key, i)
            assert torch.equal(batch[f"{key}_is_pad"][row], item[f"{key}_is_pad"]), (key, i)
        assert batch["task"][row] == item["task"]
        assert torch.equal(batch["timestamp"][row], item["timestamp"]), i  # the episode clock's input


def test_drop_last_frames_and_epochs(dataset):
    windows = InMemoryWindows(dataset, drop_n_last_frames=7, seed=3)
    assert len(windows) == len(dataset) - 7 * dataset.num_episodes
    tails = {int(e) - k for e in dataset.meta.episodes["dataset_to_index"] for k in range(1, 8)}
    seen = torch.cat([windows._next_indices(50) for _ in range(len(windows) // 50)])
    assert len(set(seen.tolist())) == len(seen)  # no repeats within an epoch
    assert not (set(seen.tolist()) & tails)  # the last 7 frames of an episode never start a window
