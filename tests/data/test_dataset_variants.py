"""Dataset variants: a new task string or the state copied as environment state, frames untouched,
loaded back through LeRobotDataset (what lerobot-train and tcfmp-train read)."""

import numpy as np
import pytest
import torch

from lerobot_tcfmp.data.dataset_variants import derive_dataset
from lerobot_tcfmp.data.insertion_demos import generate
from lerobot_tcfmp.envs.bimanual_insertion.prompts import P1, P4


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    root = tmp_path_factory.mktemp("variants") / "demos"
    generate(root, "local/variants", episodes=2, noise="low", progress=False)
    return root


def _load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("local/variants", root=root)


def test_task_variant_changes_only_the_task(demos, tmp_path):
    out = derive_dataset(demos, tmp_path / "p4", task=P4)
    base, variant = _load(demos), _load(out)
    assert variant.meta.total_episodes == base.meta.total_episodes == 2
    assert len(variant) == len(base)
    assert list(variant.meta.tasks.index) == [P4] and list(base.meta.tasks.index) == [P1]
    for i in (0, len(base) // 2, len(base) - 1):
        a, b = base[i], variant[i]
        assert a["task"] == P1 and b["task"] == P4
        for key in ("observation.state", "action", "episode_index", "frame_index"):
            assert torch.equal(a[key], b[key]), key
    assert "observation.environment_state" not in variant.meta.features
    assert not (tmp_path / "p4.partial").exists()


def test_environment_state_variant_copies_the_state(demos, tmp_path):
    out = derive_dataset(demos, tmp_path / "dp", state_as_environment_state=True)
    base, variant = _load(demos), _load(out)
    assert variant.meta.features["observation.environment_state"]["shape"] == (36,)
    for key in ("min", "max", "mean", "std"):
        np.testing.assert_array_equal(
            variant.meta.stats["observation.environment_state"][key], base.meta.stats["observation.state"][key]
        )
    for i in (0, len(base) - 1):
        a, b = base[i], variant[i]
        assert torch.equal(b["observation.environment_state"], a["observation.state"])
        assert torch.equal(b["observation.state"], a["observation.state"]) and torch.equal(b["action"], a["action"])
        assert b["task"] == P1


def test_refusals_name_the_problem(demos, tmp_path):
    with pytest.raises(FileNotFoundError, match="meta/info.json"):
        derive_dataset(tmp_path / "nothing", tmp_path / "x", task=P4)
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError, match="already exists"):
        derive_dataset(demos, tmp_path / "taken", task=P4)
    with pytest.raises(ValueError, match="non-empty"):
        derive_dataset(demos, tmp_path / "y", task="  ")
    dp = derive_dataset(demos, tmp_path / "dp", state_as_environment_state=True)
    with pytest.raises(ValueError, match="already has|no `observation.environment_state`"):
        derive_dataset(dp, tmp_path / "dp2", state_as_environment_state=True)
    assert not (tmp_path / "y").exists() and not (tmp_path / "dp2").exists()
