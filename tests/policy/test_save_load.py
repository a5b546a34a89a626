"""save_pretrained / from_pretrained round trip: every tensor equal, same actions, in a fresh process."""

import json
import subprocess
import sys

import pytest
import torch
from safetensors.torch import load_file

from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from .helpers import step_observation, tiny_policy

CHILD = r"""
import json, sys, torch
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy
policy = TCFMPPolicy.from_pretrained(sys.argv[1])
policy.eval()
obs = torch.load(sys.argv[2])
torch.manual_seed(123)
actions = [policy.select_action(obs) for _ in range(10)]
torch.save({"state_dict": policy.state_dict(), "actions": torch.stack(actions)}, sys.argv[3])
"""


@pytest.mark.parametrize("use_ema", [False, True])
def test_round_trip_in_fresh_process(tmp_path, use_ema):
    policy = tiny_policy(fake_text=False, text_embed_dim=384, use_ema=use_ema)
    with torch.no_grad():  # make every parameter, including the null text embedding, non-default
        for p in policy.parameters():
            p.add_(torch.randn_like(p) * 0.01)
    policy.update()
    policy.save_pretrained(tmp_path / "ckpt")
    policy.eval()
    obs = step_observation(policy.config, batch_size=2)
    torch.save(obs, tmp_path / "obs.pt")
    torch.manual_seed(123)
    expected = torch.stack([policy.select_action(obs) for _ in range(10)])

    out = tmp_path / "child.pt"
    subprocess.run(
        [sys.executable, "-c", CHILD, str(tmp_path / "ckpt"), str(tmp_path / "obs.pt"), str(out)],
        check=True,
        capture_output=True,
    )
    child = torch.load(out)
    ref = policy.state_dict()
    assert set(child["state_dict"]) == set(ref)
    for k, v in ref.items():
        assert torch.equal(child["state_dict"][k], v), k
    assert torch.equal(child["actions"], expected)

    saved = load_file(tmp_path / "ckpt" / "model.safetensors")
    assert set(saved) == set(ref)  # nothing silently missing (LeRobot loads with strict=False)
    cfg = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert cfg["type"] == "tcfmp" and cfg["use_ema"] is use_ema


def test_text_encoder_is_not_in_the_checkpoint(tmp_path):
    policy = tiny_policy()
    assert not any("text_encoder" in k or "sentence" in k for k in policy.state_dict())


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
