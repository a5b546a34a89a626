"""`checkpoint`: strict, corrupt-safe loading. `load_safetensors_strict` on a toy module (missing,
unexpected and reshaped weights, unreadable files), then `from_pretrained` of TC-FMP / SFP checkpoints:
config and weights that disagree, overrides that keep the shapes, a garbled config.json, the other
policy's checkpoint."""

import json
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_model, save_file

from lerobot_tcfmp.checkpoint import CheckpointMismatchError, load_safetensors_strict
from lerobot_tcfmp.sfp.modeling_sfp import SFPPolicy
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from policy_helpers import tiny_config, tiny_policy, tiny_sfp


class _Toy(torch.nn.Module):
    def __init__(self, width: int = 2, extra: bool = False):
        super().__init__()
        self.linear = torch.nn.Linear(width, 2)
        if extra:
            self.head = torch.nn.Linear(2, 1)


def _write(path: Path, module: torch.nn.Module) -> str:
    save_file({k: v.contiguous() for k, v in module.state_dict().items()}, path)
    return str(path)


def _strict(model: torch.nn.Module, model_file: str, calls: list | None = None) -> torch.nn.Module:
    """`load_safetensors_strict` with a loader that does what LeRobot's does (and records its arguments)."""

    def lerobot_load(model, model_file, map_location, strict):
        if calls is not None:
            calls.append((model_file, map_location, strict))
        load_model(model, model_file, strict=strict, device=map_location)
        return model

    return load_safetensors_strict(lerobot_load, model, model_file, "cpu", "toy")


def test_matching_file_loads_every_weight_through_lerobots_loader(tmp_path):
    torch.manual_seed(0)
    saved = _Toy()
    model_file = _write(tmp_path / "model.safetensors", saved)
    calls = []
    loaded = _strict(_Toy(), model_file, calls)
    assert calls == [(model_file, "cpu", False)]  # the keys were checked here, so LeRobot's loader is not strict
    for key, value in saved.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value), key


def test_missing_and_unexpected_keys_are_refused_before_loading(tmp_path):
    calls = []
    model_file = _write(tmp_path / "model.safetensors", _Toy())
    with pytest.raises(CheckpointMismatchError) as err:
        _strict(_Toy(extra=True), model_file, calls)
    message = str(err.value)
    assert model_file in message and "toy config" in message
    assert "missing ['head.bias', 'head.weight'], unexpected []" in message
    model_file = _write(tmp_path / "extra.safetensors", _Toy(extra=True))
    with pytest.raises(CheckpointMismatchError, match=r"missing \[\], unexpected \['head.bias', 'head.weight'\]"):
        _strict(_Toy(), model_file, calls)
    assert calls == []  # nothing was half-loaded


def test_reshaped_weights_name_both_shapes(tmp_path):
    model_file = _write(tmp_path / "model.safetensors", _Toy(width=3))
    with pytest.raises(CheckpointMismatchError) as err:
        _strict(_Toy(width=2), model_file)
    assert "`linear.weight` is (2, 3) in the file but (2, 2) for this config" in str(err.value)
    assert "missing" not in str(err.value)  # same keys: only the shape is reported


def test_many_missing_keys_are_cut_to_five(tmp_path):
    model = torch.nn.Sequential(*[torch.nn.Linear(1, 1) for _ in range(4)])  # 8 tensors
    model_file = _write(tmp_path / "model.safetensors", torch.nn.Linear(1, 1))
    first_five = r"missing \['0.bias', '0.weight', '1.bias', '1.weight', '2.bias'\]\.\.\."
    with pytest.raises(CheckpointMismatchError, match=first_five):
        _strict(model, model_file)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty"])
def test_unreadable_file_is_named_as_corrupt(tmp_path, damage):
    path = tmp_path / "model.safetensors"
    _write(path, _Toy())
    data = path.read_bytes()
    path.write_bytes({"truncated": data[:-8], "garbage": b"not a safetensors file", "empty": b""}[damage])
    with pytest.raises(ValueError, match="corrupt or truncated") as err:
        _strict(_Toy(), str(path))
    assert not isinstance(err.value, CheckpointMismatchError)  # a damaged file, not a config mismatch
    assert str(path) in str(err.value) and "re-download" in str(err.value) and "toy weights" in str(err.value)
    assert err.value.__cause__ is not None  # the reader's own error is kept


def test_a_failure_inside_lerobots_loader_is_named_as_corrupt(tmp_path):
    model_file = _write(tmp_path / "model.safetensors", _Toy())

    def failing_load(model, model_file, map_location, strict):
        raise RuntimeError("bad data offsets")

    with pytest.raises(ValueError, match=r"Could not read the toy weights .*model.safetensors: bad data offsets"):
        load_safetensors_strict(failing_load, _Toy(), model_file, "cpu", "toy")


# ---- from_pretrained of the policies ---------------------------------------------------------------
def _save(tmp_path: Path, name: str = "ckpt", **overrides) -> Path:
    policy = tiny_policy(fake_text=False, **overrides)
    policy.save_pretrained(tmp_path / name)
    return tmp_path / name


def test_config_weights_mismatch_names_field_and_tensor(tmp_path):
    ckpt = _save(tmp_path, down_dims=(16, 32))
    with pytest.raises(CheckpointMismatchError) as err:
        TCFMPPolicy.from_pretrained(ckpt, config=tiny_config(down_dims=(16, 64)))
    message = str(err.value)
    assert "down_dims=[16, 64] here, [16, 32] saved" in message
    assert "velocity_net" in message and "in the file but" in message
    assert "corrupt" not in message

    with pytest.raises(CheckpointMismatchError, match=r"use_text=False here, True saved"):
        TCFMPPolicy.from_pretrained(ckpt, config=tiny_config(use_text=False, cfg_drop_prob=0.0))


def test_overrides_that_keep_the_shapes_still_load(tmp_path):
    ckpt = _save(tmp_path)
    policy = TCFMPPolicy.from_pretrained(ckpt, config=tiny_config(horizon=32, num_inference_steps=5))
    assert policy.config.horizon == 32  # the U-Net is convolutional in time: no tensor depends on it


def test_corrupt_checkpoint_fails_loudly(tmp_path):
    policy = tiny_policy(fake_text=False, text_embed_dim=384)
    policy.save_pretrained(tmp_path / "ckpt")
    weights = tmp_path / "ckpt" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:1000])
    with pytest.raises(ValueError, match="corrupt or truncated") as err:
        TCFMPPolicy.from_pretrained(tmp_path / "ckpt")
    assert "model.safetensors" in str(err.value)


def test_mismatched_checkpoint_names_the_keys(tmp_path):
    tiny_policy(fake_text=False, text_embed_dim=384).save_pretrained(tmp_path / "ckpt")
    other = tiny_policy(fake_text=False, text_embed_dim=384, use_ema=True).config
    with pytest.raises(ValueError, match="missing .*ema"):
        TCFMPPolicy.from_pretrained(tmp_path / "ckpt", config=other)


def test_garbage_config_json_names_the_file(tmp_path):
    ckpt = _save(tmp_path)
    (ckpt / "config.json").write_text('{"type": "tcfmp", "down_dims": ')
    with pytest.raises(ValueError, match=r"config.json is not valid JSON"):
        TCFMPPolicy.from_pretrained(ckpt)
    (ckpt / "config.json").write_text(json.dumps({"type": "tcfmp", "kernel_size": "wide"}))
    with pytest.raises(ValueError, match=r"config.json is not a valid policy config"):
        TCFMPPolicy.from_pretrained(ckpt)


def test_loading_a_checkpoint_as_the_other_policy_names_its_type(tmp_path):
    tcfmp = _save(tmp_path, "tcfmp")
    with pytest.raises(TypeError, match=r"is a `tcfmp` checkpoint \(TCFMPConfig\), not `sfp`"):
        SFPPolicy.from_pretrained(tcfmp)
    tiny_sfp().save_pretrained(tmp_path / "sfp")
    with pytest.raises(TypeError, match=r"is a `sfp` checkpoint \(SFPConfig\), not `tcfmp`"):
        TCFMPPolicy.from_pretrained(tmp_path / "sfp")
