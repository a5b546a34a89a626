"""ObservationEncoder: the feature width and layout of each input set (state only, + environment state,
+ cameras, shared or one encoder per camera), as built from a policy config; and `stack_cameras`."""

import pytest
import torch

from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_tcfmp.nn.observation import ObservationEncoder, observation_encoder_from_config, stack_cameras

from policy_helpers import tiny_config

B, S, DS, DE = 3, 2, 2, 16
IMAGE = dict(image_shape=(3, 32, 32), crop_shape=(28, 28), num_keypoints=4)  # 8 features per camera


def test_state_only_is_the_flattened_state_history():
    encoder = ObservationEncoder(state_dim=DS, n_obs_steps=S)
    assert encoder.rgb_encoder is None and not encoder.use_env_state and encoder.output_dim == S * DS
    state = torch.rand(B, S, DS)
    assert torch.equal(encoder({"observation.state": state}), state.flatten(start_dim=1))


def test_environment_state_follows_the_state_at_each_step():
    encoder = ObservationEncoder(state_dim=DS, n_obs_steps=S, env_state_dim=DE)
    assert encoder.use_env_state and encoder.output_dim == S * (DS + DE)
    state, env_state = torch.rand(B, S, DS), torch.rand(B, S, DE)
    out = encoder({"observation.state": state, "observation.environment_state": env_state})
    per_step = out.view(B, S, DS + DE)
    assert torch.equal(per_step[..., :DS], state) and torch.equal(per_step[..., DS:], env_state)


@pytest.mark.parametrize("separate", [False, True])
def test_cameras_add_their_keypoint_features_in_camera_order(separate):
    torch.manual_seed(0)
    encoder = ObservationEncoder(
        state_dim=DS, n_obs_steps=S, n_cameras=2, separate_encoder_per_camera=separate, **IMAGE
    ).eval()
    assert isinstance(encoder.rgb_encoder, torch.nn.ModuleList) == separate
    assert encoder.output_dim == S * (DS + 2 * 8)
    state, images = torch.rand(B, S, DS), torch.rand(B, S, 2, *IMAGE["image_shape"])
    per_step = encoder({"observation.state": state, "observation.images": images}).view(B, S, DS + 16)
    assert torch.equal(per_step[..., :DS], state)
    for cam in range(2):
        cam_encoder = encoder.rgb_encoder[cam] if separate else encoder.rgb_encoder
        for step in range(S):
            expected = cam_encoder(images[:, step, cam])
            torch.testing.assert_close(per_step[:, step, DS + 8 * cam : DS + 8 * (cam + 1)], expected)


def test_wrong_history_length_names_the_key():
    encoder = ObservationEncoder(state_dim=DS, n_obs_steps=S)
    with pytest.raises(ValueError, match=r"`observation.state` must be \(B, n_obs_steps=2, D\), got \(3, 5, 2\)"):
        encoder({"observation.state": torch.rand(B, 5, DS)})


@pytest.mark.parametrize(
    ("overrides", "step_dim"),
    [
        ({"env_state": False}, DS),
        ({}, DS + DE),
        ({"image": True, "env_state": False}, DS + 2 * 32),
        ({"image": True, "env_state": True, "spatial_softmax_num_keypoints": 4}, DS + 2 * 4 + DE),
    ],
    ids=["state-only", "env-state", "image", "image+env-state"],
)
def test_encoder_from_config_has_the_configured_width(overrides, step_dim):
    config = tiny_config(**overrides)
    encoder = observation_encoder_from_config(config)
    assert encoder.output_dim == config.n_obs_steps * step_dim
    assert (encoder.rgb_encoder is not None) == bool(config.image_features)
    assert encoder.use_env_state == (config.env_state_feature is not None)


def test_config_with_two_cameras_and_separate_encoders():
    camera = PolicyFeature(FeatureType.VISUAL, (3, 32, 32))
    config = tiny_config(
        env_state=False,
        use_separate_rgb_encoder_per_camera=True,
        crop_shape=(28, 28),
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (DS,)),
            "observation.images.a": camera,
            "observation.images.b": camera,
        },
    )
    encoder = observation_encoder_from_config(config)
    assert len(encoder.rgb_encoder) == 2 and encoder.output_dim == config.n_obs_steps * (DS + 2 * 64)


def test_stack_cameras():
    batch = {"observation.state": torch.rand(B, DS)}
    assert stack_cameras(batch, [], add_time_dim=True) is batch  # no cameras: untouched
    a, b = torch.rand(B, 3, 8, 8), torch.rand(B, 3, 8, 8)
    batch = {"observation.images.a": a, "observation.images.b": b}
    stacked = stack_cameras(batch, ["observation.images.a", "observation.images.b"], add_time_dim=True)
    assert "observation.images" not in batch  # the caller's batch is not modified
    assert stacked["observation.images"].shape == (B, 1, 2, 3, 8, 8)
    assert torch.equal(stacked["observation.images"][:, 0, 1], b)
    history = {"observation.images.a": torch.rand(B, S, 3, 8, 8)}
    assert stack_cameras(history, ["observation.images.a"], add_time_dim=False)["observation.images"].shape == (
        B,
        S,
        1,
        3,
        8,
        8,
    )
    with pytest.raises(KeyError, match=r"observation.images.c"):
        stack_cameras(batch, ["observation.images.a", "observation.images.c"], add_time_dim=True)
