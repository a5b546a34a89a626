"""Streaming Flow Policy baseline (SFPPolicy / SFPModel): loss, the state-to-action map, streaming,
errors, the image variant and an exact save/load round trip. The flow itself: tests/flow/test_streaming.py."""

import subprocess
import sys

import pytest
import torch

from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature

from lerobot_tcfmp.sfp.modeling_sfp import SFPPolicy

from policy_helpers import tiny_sfp_config

STATS = {
    "observation.state": {"min": torch.tensor([0.0, 20.0]), "max": torch.tensor([500.0, 520.0])},
    "action": {"min": torch.tensor([10.0, 0.0]), "max": torch.tensor([510.0, 400.0])},
}


def _batch(b: int = 3, image: bool = False) -> dict:
    batch = {
        "observation.state": torch.rand(b, 2, 2) * 2 - 1,
        "action": torch.rand(b, 16, 2) * 2 - 1,
        "action_is_pad": torch.zeros(b, 16, dtype=torch.bool),
    }
    if image:
        batch["observation.image"] = torch.rand(b, 2, 3, 32, 32)
    else:
        batch["observation.environment_state"] = torch.rand(b, 2, 16)
    return batch


def test_loss_shapes_and_gradients():
    policy = SFPPolicy(tiny_sfp_config())
    loss, info = policy.forward(_batch())
    assert loss.ndim == 0 and info["sfp_loss"] > 0
    loss.backward()
    assert all(p.grad is not None for p in policy.model.velocity_net.parameters())
    per_sample, _ = policy.forward(_batch(), reduction="none")
    assert per_sample.shape == (3,)
    with pytest.raises(ValueError, match="horizon=16"):
        policy.forward(dict(_batch(), action=torch.zeros(3, 10, 2)))


def test_state_to_action_map_matches_min_max_normalisation():
    policy = SFPPolicy(tiny_sfp_config(), dataset_stats=STATS)
    raw = torch.tensor([[130.0, 260.0]])  # one position, in both state and action units
    s_n = (
        2
        * (raw - STATS["observation.state"]["min"])
        / (STATS["observation.state"]["max"] - STATS["observation.state"]["min"])
        - 1
    )
    a_n = 2 * (raw - STATS["action"]["min"]) / (STATS["action"]["max"] - STATS["action"]["min"]) - 1
    obs = {"observation.state": s_n.unsqueeze(1).repeat(1, 2, 1)}
    assert torch.allclose(policy.model.start_point(obs, None), a_n, atol=1e-6)


def test_without_the_state_the_first_chunk_starts_at_the_datasets_mean_action(tmp_path):
    stats = {**STATS, "action": {**STATS["action"], "mean": torch.tensor([60.0, 300.0])}}
    policy = SFPPolicy(tiny_sfp_config(start_from_state=False), dataset_stats=stats)
    a_min, a_max = STATS["action"]["min"], STATS["action"]["max"]
    mean_n = 2 * (stats["action"]["mean"] - a_min) / (a_max - a_min) - 1
    assert policy.config.start_action == pytest.approx(mean_n.tolist())  # saved with the config
    obs = {"observation.state": torch.zeros(3, 2, 2)}
    assert torch.allclose(policy.model.start_point(obs, None), mean_n.expand(3, 2))
    carry = torch.full((3, 2), 0.5)
    assert torch.equal(policy.model.start_point(obs, carry), carry)  # later chunks: where the last one ended
    policy.save_pretrained(tmp_path)
    assert SFPPolicy.from_pretrained(tmp_path).config.start_action == pytest.approx(mean_n.tolist())
    # a config from before the field (start_action null) keeps its old start, 0, also when LeRobot's make_policy
    # hands the dataset statistics to a loaded checkpoint (resume, fine-tuning)
    old = SFPPolicy(tiny_sfp_config(start_from_state=False))
    assert old.config.start_action is None and torch.equal(old.model.start_point(obs, None), torch.zeros(3, 2))
    loaded = SFPPolicy(tiny_sfp_config(start_from_state=False, pretrained_path=str(tmp_path)), dataset_stats=stats)
    assert loaded.config.start_action is None
    mean_std = tiny_sfp_config(start_from_state=False)
    mean_std.normalization_mapping = {**mean_std.normalization_mapping, "ACTION": NormalizationMode.MEAN_STD}
    assert SFPPolicy(mean_std, dataset_stats=stats).config.start_action == (0.0, 0.0)
    no_mean = tiny_sfp_config(start_from_state=False)
    with pytest.raises(ValueError, match="lack 'mean'"):
        SFPPolicy(no_mean, dataset_stats=STATS)
    with pytest.raises(ValueError, match="start_action"):
        tiny_sfp_config(start_from_state=False, start_action=(0.0, 0.0, 0.0)).validate_features()


def test_streaming_is_euler_on_the_velocity_and_carries_over():
    policy = SFPPolicy(tiny_sfp_config(n_action_steps=4, integration_steps_per_action=2), dataset_stats=STATS)
    calls = []

    def constant_velocity(a, tau, obs_cond):
        calls.append(tau.clone())
        return torch.ones_like(a)

    policy.model.velocity = constant_velocity
    policy.eval()
    step = {"observation.state": torch.zeros(2, 2), "observation.environment_state": torch.zeros(2, 16)}
    first = [policy.select_action(step) for _ in range(4)]
    start = policy.model.start_point({"observation.state": torch.zeros(2, 2, 2)}, None)
    for i, a in enumerate(first):  # a(tau_i) = start + i / H_a for v = 1
        assert torch.allclose(a, start + i / 4)
    assert len(calls) == 8  # H_a actions x 2 Euler steps each, one chunk
    assert torch.allclose(torch.stack([c[0] for c in calls]), torch.arange(8) / 8)
    nxt = policy.select_action(step)  # the next chunk starts where the flow ended
    assert torch.allclose(nxt, start + 1.0)
    policy.reset()
    assert torch.allclose(policy.select_action(step), start)


def test_streamed_actions_equal_a_plain_euler_loop_for_a_state_dependent_velocity():
    """SFP integrates with `flow/solvers.integrate`; the actions equal the plain Euler loop it replaced."""
    policy = SFPPolicy(tiny_sfp_config(n_action_steps=4, integration_steps_per_action=3), dataset_stats=STATS)

    def velocity(a, tau, obs_cond):
        return -0.7 * a + tau[:, None] + obs_cond[:, : a.shape[1]]

    policy.model.velocity = velocity
    policy.eval()
    torch.manual_seed(0)
    step = {"observation.state": torch.randn(2, 2), "observation.environment_state": torch.randn(2, 16)}
    actions = torch.stack([policy.select_action(step) for _ in range(4)], dim=1)
    obs = {k: v.unsqueeze(1).repeat(1, 2, 1) for k, v in step.items()}
    obs_cond = policy.model.obs_encoder(obs)
    a, dt, expected = policy.model.start_point(obs, None), 1.0 / 12, []
    for k in range(12):
        if k % 3 == 0:
            expected.append(a)
        a = a + dt * velocity(a, torch.full((2,), k * dt), obs_cond)
    torch.testing.assert_close(actions, torch.stack(expected, dim=1), rtol=1e-5, atol=1e-6)


def test_select_action_errors_name_the_fix():
    policy = SFPPolicy(tiny_sfp_config())
    with pytest.raises(ValueError, match="observation.environment_state"):
        policy.select_action({"observation.state": torch.zeros(1, 2)})
    policy.select_action({"observation.state": torch.zeros(1, 2), "observation.environment_state": torch.zeros(1, 16)})
    with pytest.raises(ValueError, match="reset"):
        policy.select_action(
            {"observation.state": torch.zeros(2, 2), "observation.environment_state": torch.zeros(2, 16)}
        )
    with pytest.raises(ValueError, match="start_from_state"):
        tiny_sfp_config(output_features={"action": PolicyFeature(FeatureType.ACTION, (3,))}).validate_features()
    with pytest.raises(ValueError, match="n_action_steps"):
        tiny_sfp_config(n_action_steps=15)


def test_image_variant_and_exact_save_load_round_trip(tmp_path):
    torch.manual_seed(0)
    policy = SFPPolicy(tiny_sfp_config(image=True), dataset_stats=STATS)
    policy.forward(_batch(image=True))[0].backward()
    policy.save_pretrained(tmp_path / "ckpt")
    # A fresh process: nothing can leak from this one's module state.
    code = (
        "import sys, torch; import lerobot_tcfmp; from lerobot_tcfmp.sfp.modeling_sfp import SFPPolicy;"
        f"p = SFPPolicy.from_pretrained({str(tmp_path / 'ckpt')!r});"
        f"torch.save(p.state_dict(), {str(tmp_path / 'sd.pt')!r})"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)
    loaded = torch.load(tmp_path / "sd.pt")
    original = policy.state_dict()
    assert loaded.keys() == original.keys()
    assert all(torch.equal(loaded[k], original[k]) for k in original)
    assert not torch.equal(loaded["model.state_to_action_scale"], torch.ones(2))  # the stats map was saved

    truncated = tmp_path / "bad"
    truncated.mkdir()
    (truncated / "config.json").write_bytes((tmp_path / "ckpt" / "config.json").read_bytes())
    (truncated / "model.safetensors").write_bytes((tmp_path / "ckpt" / "model.safetensors").read_bytes()[:1000])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        SFPPolicy.from_pretrained(truncated)
