"""Offline weight averaging (`lerobot_tcfmp.benchmarking.checkpoint_average`): the averaged folder loads as
a TC-FMP policy whose every float tensor (weights and EMA) is the mean of the inputs', integer tensors come
from the last input, and checkpoints of different runs are refused."""

import json

import pytest
import torch

from lerobot_tcfmp.benchmarking.checkpoint_average import PROVENANCE_FILE, average_checkpoints
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from policy_helpers import tiny_config


def _saved(tmp_path, name, seed, **overrides):
    torch.manual_seed(seed)
    policy = TCFMPPolicy(tiny_config(use_ema=True, **overrides))
    with torch.no_grad():  # make the EMA copy differ from the weights, as after training
        for p in policy.ema.module.parameters():
            p.add_(torch.randn_like(p))
    policy.ema.n_averaged.fill_(seed + 1)
    policy.save_pretrained(tmp_path / name)
    return tmp_path / name, policy.state_dict()


def test_average_is_the_mean_and_loads(tmp_path):
    paths, sds = zip(*[_saved(tmp_path, f"c{i}", seed=i) for i in range(3)], strict=True)
    out = average_checkpoints(list(paths), tmp_path / "avg")
    loaded = TCFMPPolicy.from_pretrained(out).state_dict()
    n_float = 0
    for key, value in loaded.items():
        if value.is_floating_point():
            expected = torch.stack([sd[key].double() for sd in sds]).mean(0).to(value.dtype)
            torch.testing.assert_close(value, expected, rtol=0, atol=1e-7)
            n_float += 1
        else:
            assert torch.equal(value, sds[-1][key]), key
    assert n_float > 10
    assert loaded["ema.n_averaged"].item() == 3
    assert json.loads((out / PROVENANCE_FILE).read_text())["checkpoints"] == [str(p) for p in paths]
    # an averaged folder can itself be an input (its provenance file is not compared)
    average_checkpoints([out, paths[0]], tmp_path / "avg2")


def test_refuses_checkpoints_of_different_runs(tmp_path):
    a, _ = _saved(tmp_path, "a", seed=0)
    b, _ = _saved(tmp_path, "b", seed=1, guidance_scale=1.0)
    with pytest.raises(ValueError, match="config.json differs"):
        average_checkpoints([a, b], tmp_path / "avg")
    assert not (tmp_path / "avg").exists()
    with pytest.raises(ValueError, match="at least two"):
        average_checkpoints([a], tmp_path / "avg")
    with pytest.raises(FileNotFoundError, match="no model.safetensors"):
        average_checkpoints([a, tmp_path], tmp_path / "avg")
