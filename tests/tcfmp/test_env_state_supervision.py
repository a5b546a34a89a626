"""`env_state_supervision_weight`: the environment state becomes a training target of the image encoder, never an
input, so the trained policy runs on cameras and `observation.state` alone (a sim or real robot's features)."""

import json

import pytest
import torch

from lerobot.policies.factory import make_pre_post_processors

from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from policy_helpers import step_observation, tiny_config, tiny_policy, training_batch, with_fake_text

ENV = "observation.environment_state"


def test_the_environment_state_moves_from_the_inputs_to_the_targets():
    cfg = tiny_config(image=True, env_state_supervision_weight=1.0)
    policy = with_fake_text(TCFMPPolicy(cfg))
    assert ENV not in cfg.input_features and cfg.env_state_feature is None
    assert cfg.supervision_features[ENV].shape == (16,)
    assert policy.model.env_state_head.out_features == 16
    # the observation features no longer hold the 16 keypoints: state (2) + image (64) per step
    assert policy.model.obs_encoder.output_dim == cfg.n_obs_steps * (2 + 64)


def test_bad_setups_name_the_fix():
    with pytest.raises(ValueError, match="tcfmp-convert-pusht --environment-state"):
        TCFMPPolicy(tiny_config(image=True, env_state=False, env_state_supervision_weight=1.0))
    with pytest.raises(ValueError, match="no camera input"):
        TCFMPPolicy(tiny_config(image=False, env_state_supervision_weight=1.0))
    with pytest.raises(ValueError, match="env_state_supervision_weight"):
        tiny_config(image=True, env_state_supervision_weight=-1.0)


def test_the_loss_adds_weight_times_the_heads_error():
    policy = tiny_policy(image=True, env_state_supervision_weight=1.0)
    batch = policy._stack_images(training_batch(policy.config, batch_size=8), add_time_dim=False)
    batch[ENV] = torch.rand(8, policy.config.n_obs_steps, 16)
    policy.config.cfg_drop_prob = 0.0
    torch.manual_seed(1)
    with_head = policy.compute_losses(batch)
    _, image_features = policy.model._encode(batch)
    head_error = policy.model.env_state_loss(batch, image_features)
    policy.config.env_state_supervision_weight = 3.0
    torch.manual_seed(1)
    tripled = policy.compute_losses(batch)
    assert torch.allclose(tripled - with_head, 2.0 * head_error, atol=1e-5)
    assert (head_error > 0).all()


def test_the_heads_error_trains_the_image_encoder():
    policy = tiny_policy(image=True, env_state_supervision_weight=1.0)
    batch = policy._stack_images(training_batch(policy.config, batch_size=4), add_time_dim=False)
    batch[ENV] = torch.rand(4, policy.config.n_obs_steps, 16)
    _, image_features = policy.model._encode(batch)
    policy.model.env_state_loss(batch, image_features).sum().backward()
    # (the tiny 28 x 28 crop leaves the trunk a 1 x 1 map, which spatial softmax turns into constant keypoints,
    # so the encoder's last layer is the one that can be checked here)
    encoder_grad = policy.model.obs_encoder.rgb_encoder.out[0].weight.grad
    assert encoder_grad is not None and encoder_grad.abs().sum() > 0
    assert all(p.grad is None for p in policy.model.velocity_net.parameters())


def test_a_batch_without_the_target_is_refused():
    policy = tiny_policy(image=True, env_state_supervision_weight=1.0)
    with pytest.raises(ValueError, match="needs `observation.environment_state` in every training batch"):
        policy.forward(training_batch(policy.config, batch_size=2))


def test_saved_policy_runs_without_the_environment_state(tmp_path):
    policy = tiny_policy(image=True, env_state_supervision_weight=0.5)
    policy.save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert ENV not in saved["input_features"] and saved["supervision_features"][ENV]["shape"] == [16]
    loaded = with_fake_text(TCFMPPolicy.from_pretrained(tmp_path))
    assert ENV not in loaded.config.input_features and loaded.config.supervision_features[ENV].shape == (16,)
    for key, value in policy.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key
    loaded.eval()
    obs = step_observation(loaded.config)
    assert ENV not in obs
    assert loaded.select_action(obs).shape == (1, 2)


def test_the_normaliser_scales_the_target_like_an_input():
    cfg = tiny_config(image=True, env_state_supervision_weight=1.0)
    TCFMPPolicy(cfg)
    stats = {
        "observation.state": {"min": torch.zeros(2), "max": torch.ones(2)},
        "action": {"min": torch.zeros(2), "max": torch.ones(2)},
        "observation.image": {"mean": torch.zeros(3, 1, 1), "std": torch.ones(3, 1, 1)},
        ENV: {"min": torch.zeros(16), "max": torch.full((16,), 512.0)},
    }
    preprocessor, _ = make_pre_post_processors(cfg, dataset_stats=stats)
    out = preprocessor({**step_observation(cfg), ENV: torch.full((1, 16), 384.0)})
    assert torch.allclose(out[ENV], torch.full((1, 16), 0.5))  # MIN_MAX to [-1, 1]
    out = preprocessor(step_observation(cfg))  # at inference the target is absent, and nothing asks for it
    assert ENV not in out


def test_an_unnormalised_target_is_refused_with_the_cause():
    """lerobot-train rebuilds a loaded normaliser without `supervision_features` (--resume, --policy.path): raw
    keypoints (pixels) must not reach the loss silently."""
    policy = tiny_policy(image=True, env_state_supervision_weight=1.0)
    batch = training_batch(policy.config, batch_size=2)
    batch[ENV] = torch.full((2, policy.config.n_obs_steps, 16), 256.0)
    with pytest.raises(ValueError, match="unnormalised.*tcfmp-train"):
        policy.forward(batch)
