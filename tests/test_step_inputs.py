"""`step_inputs`: what one select_action step accepts. NaN/inf observations are refused before anything is
queued, non-finite generated actions are never queued, and dtypes are converted as LeRobot's env pipeline
would (or refused naming the key, the dtype and what is accepted). Through both policies."""

import pytest
import torch

from policy_helpers import TINY_POLICIES, queue_lengths, step_observation, tiny_config, tiny_policy


@pytest.mark.parametrize("kind", TINY_POLICIES)
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_observation_is_refused_and_nothing_is_queued(kind, bad):
    policy = TINY_POLICIES[kind]()
    policy.eval()
    good = step_observation(tiny_config(), batch_size=2)
    policy.select_action(good)  # mid-episode: the queues and SFP's carried action are in use
    before = queue_lengths(policy)
    carry = getattr(policy, "_carry", None)
    obs = dict(good, **{"observation.environment_state": good["observation.environment_state"].clone()})
    obs["observation.environment_state"][1, 3] = bad
    with pytest.raises(ValueError, match=r"observation.environment_state.*NaN or inf.*rows \[1\]"):
        policy.select_action(obs)
    assert queue_lengths(policy) == before
    if kind == "sfp":
        assert policy._carry is carry
    for _ in range(2 * policy.config.n_action_steps):  # the episode goes on, never with a NaN action
        assert torch.isfinite(policy.select_action(good)).all()


@pytest.mark.parametrize("kind", TINY_POLICIES)
def test_non_finite_generated_actions_raise_and_queue_nothing(kind):
    policy = TINY_POLICIES[kind]()
    policy.eval()
    with torch.no_grad():
        next(policy.model.velocity_net.parameters()).fill_(float("nan"))  # diverged weights
    with pytest.raises(FloatingPointError, match="non-finite actions"):
        policy.select_action(step_observation(tiny_config()))
    assert queue_lengths(policy) == {k: 0 for k in policy._queues}


def _actions(policy, obs, seed=0):
    policy.reset()
    torch.manual_seed(seed)
    return policy.select_action(obs)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float16, torch.int64])
def test_state_dtypes_are_converted_like_lerobot(dtype):
    policy = tiny_policy()
    policy.eval()
    obs = step_observation(policy.config)
    obs["observation.state"] = torch.tensor([[3.0, 7.0]])
    obs["observation.environment_state"] = torch.arange(16.0).unsqueeze(0)
    expected = _actions(policy, obs)
    converted = {**obs, **{k: obs[k].to(dtype) for k in ("observation.state", "observation.environment_state")}}
    assert torch.equal(_actions(policy, converted), expected)


def test_uint8_images_are_converted_channel_first_or_last():
    policy = tiny_policy(image=True, env_state=False)
    policy.eval()
    obs = step_observation(policy.config)
    pixels = torch.randint(0, 256, (1, 3, 32, 32), dtype=torch.uint8)
    expected = _actions(policy, {**obs, "observation.image": pixels.float() / 255})
    assert torch.equal(_actions(policy, {**obs, "observation.image": pixels}), expected)
    hwc = pixels.permute(0, 2, 3, 1).contiguous()  # (B, H, W, C) as the env renders it
    assert torch.equal(_actions(policy, {**obs, "observation.image": hwc}), expected)


def test_unconvertible_dtypes_name_key_dtype_and_expected():
    policy = tiny_policy(image=True, env_state=False)
    policy.eval()
    obs = step_observation(policy.config)
    with pytest.raises(ValueError, match=r"`observation.image` has dtype torch.int32.*uint8"):
        policy.select_action({**obs, "observation.image": torch.zeros(1, 3, 32, 32, dtype=torch.int32)})
    with pytest.raises(ValueError, match=r"`observation.state` has dtype torch.bool"):
        policy.select_action({**obs, "observation.state": torch.zeros(1, 2, dtype=torch.bool)})
    assert queue_lengths(policy) == {k: 0 for k in policy._queues}


@pytest.mark.parametrize(("visual", "scale"), [("MEAN_STD", 255.0), ("IDENTITY", 255.0), ("IDENTITY", 2.0)])
def test_float_images_in_0_255_are_refused_and_nothing_is_queued(visual, scale):
    policy = tiny_policy(image=True, env_state=False, normalization_mapping={"VISUAL": visual})
    policy.eval()
    obs = step_observation(policy.config)
    with pytest.raises(ValueError, match=r"`observation.image` reaches .*looks like a 0\.\.255 image.*divide by 255"):
        policy.select_action({**obs, "observation.image": obs["observation.image"] * scale})
    assert queue_lengths(policy) == {k: 0 for k in policy._queues}
    policy.select_action(obs)  # a [0, 1] image after the refusal: the episode starts normally


@pytest.mark.parametrize("visual", ["MEAN_STD", "MIN_MAX"])
def test_normalised_float_images_pass(visual):
    """What the pre-processor hands `select_action`: [0, 1] images normalised, e.g. with ImageNet's mean/std
    (about -2.1 to 2.6), or a channel of small training std (10x wider)."""
    policy = tiny_policy(image=True, env_state=False, normalization_mapping={"VISUAL": visual})
    policy.eval()
    obs = step_observation(policy.config)
    image = (obs["observation.image"] - 0.45) / 0.225
    assert image.max() > 1.5
    policy.select_action({**obs, "observation.image": image * 10})
