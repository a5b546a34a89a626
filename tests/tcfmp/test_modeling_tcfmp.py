"""TCFMPPolicy / TCFMPModel: the flow-matching loss, CFG dropout, the text cache, select_action's chunks and
batched guidance, input errors, EMA, and the save_pretrained / from_pretrained round trip in a fresh process."""

import json
import subprocess
import sys

import pytest
import torch
from safetensors.torch import load_file

from lerobot_tcfmp.flow import guidance

from policy_helpers import step_observation, tiny_policy, training_batch


@pytest.mark.parametrize("image", [False, True])
def test_forward_loss_and_backward(image):
    policy = tiny_policy(image=image, env_state=not image)
    batch = training_batch(policy.config)
    loss, info = policy.forward(batch)
    assert loss.ndim == 0 and torch.isfinite(loss) and "fm_loss" in info
    loss.backward()
    grads = [p.grad for p in policy.model.velocity_net.parameters()]
    assert all(g is not None for g in grads)
    per_sample, _ = policy.forward(batch, reduction="none")
    assert per_sample.shape == (4,)


def test_loss_target_is_z_minus_eps(monkeypatch):
    """With a velocity net that outputs exactly z - eps the loss is 0: the target is the OT velocity."""
    policy = tiny_policy()
    batch = training_batch(policy.config)
    captured = {}
    real_randn_like = torch.randn_like

    def fake_randn_like(x):
        captured["eps"] = real_randn_like(x)
        return captured["eps"]

    monkeypatch.setattr(torch, "randn_like", fake_randn_like)
    z = batch["action"]
    policy.model.velocity_net.forward = lambda x_t, t, cond: z - captured["eps"]
    loss, _ = policy.forward(batch)
    assert loss.item() == pytest.approx(0.0, abs=1e-10)


def test_padding_mask():
    policy = tiny_policy()
    batch = training_batch(policy.config, batch_size=2)
    batch["action_is_pad"][:, 10:] = True
    # A position-wise velocity net (the U-Net mixes positions through its convolutions).
    policy.model.velocity_net.forward = lambda x_t, t, cond: 0.5 * x_t
    torch.manual_seed(1)
    l1, _ = policy.forward(batch, reduction="none")
    batch["action"][:, 10:] = 1e6  # padded actions must not matter
    torch.manual_seed(1)
    l2, _ = policy.forward(batch, reduction="none")
    assert torch.allclose(l1, l2)


def test_cfg_drop_replaces_text_with_null(monkeypatch):
    policy = tiny_policy(cfg_drop_prob=0.5)
    seen = []
    real = policy.model.velocity_net.forward
    policy.model.velocity_net.forward = lambda x, t, cond: seen.append(cond) or real(x, t, cond)
    torch.manual_seed(0)
    policy.forward(training_batch(policy.config, batch_size=64))
    text_part = seen[0][:, -policy.config.text_embed_dim :]
    is_null = (text_part == policy.model.null_text_embedding).all(dim=1)
    assert 10 < is_null.sum().item() < 54  # about half of 64 dropped


def test_missing_instruction_is_a_clear_training_error():
    policy = tiny_policy()
    batch = training_batch(policy.config)
    del batch["task"]
    with pytest.raises(ValueError, match="instruction"):
        policy.forward(batch)
    policy.config.instruction = "Push the block to goal zone."
    policy.forward(batch)  # the configured instruction overrides / replaces the dataset's


def test_text_cache_encodes_each_string_once():
    policy = tiny_policy()
    policy.eval()
    for task in ["P1", "P2", "P1", "P2", "P1"]:
        policy.reset()
        policy.select_action(step_observation(policy.config, batch_size=3, task=task))
    assert policy.fake_encode.calls == [["P1"], ["P2"]]
    policy.train()
    policy.forward(training_batch(policy.config, tasks=["P1", "P3", "P3", "P2"]))
    assert policy.fake_encode.calls[-1] == ["P3"] and len(policy.fake_encode.calls) == 3


def test_select_action_queue_and_reset():
    policy = tiny_policy()
    policy.eval()
    calls = []
    real = policy.model.encode_observations
    policy.model.encode_observations = lambda b: calls.append(1) or real(b)
    obs = step_observation(policy.config, batch_size=2)
    actions = [policy.select_action(obs) for _ in range(2 * policy.config.n_action_steps + 1)]
    assert all(a.shape == (2, 2) for a in actions)
    assert len(calls) == 3  # one chunk per n_action_steps steps; the observation encoded once per chunk
    assert len(policy._queues["action"]) == policy.config.n_action_steps - 1
    policy.reset()
    assert len(policy._queues["action"]) == 0 and len(policy._queues["observation.state"]) == 0
    policy.select_action(obs)
    assert len(calls) == 4


def test_passes_per_chunk_batched_cfg_and_skips():
    """Heun with S steps = 2S passes; CFG batched in the same passes; w = 1 or no text -> batch B."""
    policy = tiny_policy(num_inference_steps=3, solver="heun")
    policy.eval()
    sizes = []
    real = policy.model.velocity_net.forward
    policy.model.velocity_net.forward = lambda x, t, c: sizes.append(x.shape[0]) or real(x, t, c)
    policy.select_action(step_observation(policy.config, batch_size=2))
    assert sizes == [4] * 6
    sizes.clear()
    policy.reset()
    policy.select_action(step_observation(policy.config, batch_size=2, task=None))  # no text: no guidance
    assert sizes == [2] * 6
    sizes.clear()
    policy.reset()
    policy.select_action(step_observation(policy.config, batch_size=2, task=""))  # empty task: null cond
    assert sizes == [2] * 6
    sizes.clear()
    policy.config.guidance_scale = 1.0
    policy.reset()
    policy.select_action(step_observation(policy.config, batch_size=2))
    assert sizes == [2] * 6


def test_chunk_equals_manual_guided_heun():
    policy = tiny_policy(num_inference_steps=2, solver="heun", guidance_scale=3.0)
    policy.eval()
    obs = step_observation(policy.config, batch_size=1)
    noise = torch.randn(1, policy.config.horizon, 2)
    actions = policy.select_action(obs, noise=noise)
    model = policy.model
    stacked = {k: v.unsqueeze(1).repeat(1, 2, *([1] * (v.ndim - 1))) for k, v in obs.items() if k != "task"}
    obs_cond = model.encode_observations(stacked)
    emb = policy.text_encoder(obs["task"])
    c, c0 = model.conditioning(obs_cond, emb), model.conditioning(obs_cond, None)

    def v(x, t):
        tb = t.expand(1)
        return guidance.combine(model.velocity_net(x, tb, c0), model.velocity_net(x, tb, c), 3.0)

    x, h = noise, 0.5
    for i in range(2):
        t = torch.tensor(i * h)
        k1 = v(x, t)
        k2 = v(x + h * k1, t + h)
        x = x + h / 2 * (k1 + k2)
    assert torch.allclose(actions, x[:, 1], atol=1e-5)  # executed actions start at n_obs_steps - 1


def test_noise_temperature_scales_the_drawn_noise():
    """The drawn initial noise is N(0, T^2): the chunk equals the chunk from T x the same draw; T = 0
    integrates from the origin, so two calls give the same chunk."""
    policy = tiny_policy(num_inference_steps=3, guidance_scale=2.0, noise_temperature=0.5)
    policy.eval()
    obs = {
        k: v.unsqueeze(1).repeat(1, 2, *([1] * (v.ndim - 1))) if k != "task" else v
        for k, v in step_observation(policy.config, batch_size=2).items()
    }
    torch.manual_seed(7)
    drawn = policy.predict_action_chunk(obs)
    torch.manual_seed(7)
    explicit = policy.predict_action_chunk(obs, noise=0.5 * torch.randn(2, policy.config.horizon, 2))
    torch.testing.assert_close(drawn, explicit)
    policy.config.noise_temperature = 0.0
    first, second = policy.predict_action_chunk(obs), policy.predict_action_chunk(obs)
    torch.testing.assert_close(first, second, rtol=0, atol=0)
    zero = policy.predict_action_chunk(obs, noise=torch.zeros(2, policy.config.horizon, 2))
    torch.testing.assert_close(first, zero, rtol=0, atol=0)
    assert not torch.allclose(first, drawn)


def test_bad_inputs_are_named():
    policy = tiny_policy()
    policy.eval()
    obs = step_observation(policy.config)
    obs["observation.state"] = torch.rand(1, 5)
    with pytest.raises(ValueError, match=r"observation.state.*\(B, 2\)"):
        policy.select_action(obs)
    obs = step_observation(policy.config)
    del obs["observation.environment_state"]
    with pytest.raises(ValueError, match="environment_state"):
        policy.select_action(obs)
    obs = step_observation(policy.config, batch_size=2)
    obs["task"] = ["a", "b", "c"]
    with pytest.raises(ValueError, match="task"):
        policy.select_action(obs)
    with pytest.raises(ValueError, match="noise"):
        policy.select_action(step_observation(policy.config), noise=torch.randn(1, 3, 2))


def test_fmp_without_text_and_ema():
    policy = tiny_policy(use_text=False, cfg_drop_prob=0.0, solver="euler", use_ema=True, ema_decay=0.5)
    assert policy.text_encoder is None
    batch = training_batch(policy.config)
    del batch["task"]
    opt = torch.optim.SGD(policy.get_optim_params(), lr=0.1)
    for _ in range(2):  # the first update copies the weights, the second averages
        opt.zero_grad()
        loss, _ = policy.forward(batch)
        loss.backward()
        opt.step()
        policy.update()
    p_model = next(policy.model.velocity_net.parameters())
    p_ema = next(policy.ema.module.velocity_net.parameters())
    assert not torch.equal(p_model, p_ema)  # EMA lags the weights
    assert any(k.startswith("ema.") for k in policy.state_dict())
    policy.eval()
    assert policy.select_action(step_observation(policy.config, task=None)).shape == (1, 2)


def test_wrong_image_size_names_the_env_flags():
    policy = tiny_policy(image=True, env_state=False)
    policy.eval()
    obs = step_observation(policy.config)
    obs["observation.image"] = torch.rand(1, 3, 48, 48)
    with pytest.raises(ValueError, match="observation_height=32"):
        policy.select_action(obs)


def test_empty_instruction_gets_the_sampling_models_null_embedding_with_ema():
    """With EMA the EMA copy samples, so an empty task must get the EMA copy's null embedding."""
    policy = tiny_policy(use_ema=True, solver="euler", num_inference_steps=1)
    policy.eval()
    with torch.no_grad():
        policy.model.null_text_embedding.fill_(1.0)
        policy.ema.module.null_text_embedding.fill_(-2.0)
    seen = []
    real = policy.ema.module.velocity_net.forward
    policy.ema.module.velocity_net.forward = lambda x, t, c: seen.append(c) or real(x, t, c)
    obs = step_observation(policy.config, batch_size=2)
    obs["task"] = ["Push the block.", ""]
    policy.select_action(obs)
    text_part = seen[0][:, -policy.config.text_embed_dim :]  # batched CFG: rows [cond (2), null (2)]
    assert torch.equal(text_part[1], policy.ema.module.null_text_embedding)  # the empty task
    assert torch.equal(text_part[2], text_part[3]) and torch.equal(text_part[2], text_part[1])  # null branch
    assert not torch.equal(text_part[0], text_part[1])


def test_instructions_are_read_only_when_replanning():
    policy = tiny_policy()
    policy.eval()
    reads = []
    real = policy._instructions
    policy._instructions = lambda batch, n: reads.append(1) or real(batch, n)
    obs = step_observation(policy.config, batch_size=2)
    for _ in range(2 * policy.config.n_action_steps):
        policy.select_action(obs)
    assert len(reads) == 2  # one per chunk, not one per control step


# ---- save_pretrained / from_pretrained ------------------------------------------------------------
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


@pytest.mark.lerobot_cli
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
