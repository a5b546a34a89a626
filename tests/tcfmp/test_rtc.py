"""TC-FMP's Real-Time Chunking (`predict_action_chunk(..., inference_delay=, prev_chunk_left_over=)`) and its
declaration for LeRobot 0.7's asynchronous inference (`chunk_inference_spec`)."""

import importlib.util
from types import SimpleNamespace

import pytest
import torch

from policy_helpers import step_observation, tiny_policy

HAS_CHUNK_INFERENCE = importlib.util.find_spec("lerobot.policies.chunk") is not None


def _stacked(policy, batch_size: int = 2) -> dict:
    """One observation repeated H_o times, (B, S, ...), and the task."""
    obs = step_observation(policy.config, batch_size=batch_size)
    s = policy.config.n_obs_steps
    return {k: v if k == "task" else v.unsqueeze(1).repeat(1, s, *([1] * (v.ndim - 1))) for k, v in obs.items()}


@pytest.mark.parametrize("n_obs_steps", [1, 2])
def test_the_chunk_is_every_action_from_the_current_step_and_select_action_runs_its_start(n_obs_steps):
    policy = tiny_policy(n_obs_steps=n_obs_steps, guidance_scale=2.0).eval()
    batch = _stacked(policy)
    noise = torch.randn(2, policy.config.horizon, 2)
    chunk = policy.predict_action_chunk(batch, noise=noise)
    assert chunk.shape == (2, policy.config.horizon - n_obs_steps + 1, 2) == (2, policy.executable_steps, 2)
    first = policy.plan_chunk(batch, policy._stack_images(batch, add_time_dim=True), noise=noise)
    torch.testing.assert_close(first, chunk[:, : policy.config.n_action_steps], rtol=0, atol=0)


def test_no_leftover_and_no_delay_is_exactly_todays_sampler():
    policy = tiny_policy(guidance_scale=3.0).eval()
    batch, noise = _stacked(policy), torch.randn(2, policy.config.horizon, 2)
    plain = policy.predict_action_chunk(batch, noise=noise)
    torch.testing.assert_close(
        policy.predict_action_chunk(batch, noise=noise, inference_delay=0, prev_chunk_left_over=None),
        plain,
        rtol=0,
        atol=0,
    )


def test_the_leftover_steers_the_delayed_prefix_and_only_with_guidance_on():
    """With a leftover far from what the policy would plan, the first d actions move to it; a larger guidance
    weight moves them closer; the last actions, beyond the execution horizon, move far less."""
    policy = tiny_policy(guidance_scale=1.0, num_inference_steps=10).eval()
    batch, noise = _stacked(policy), torch.randn(2, policy.config.horizon, 2)
    plain = policy.predict_action_chunk(batch, noise=noise)
    leftover = torch.full((6, 2), 0.9)  # (L, A), as LeRobot's engine passes it
    errors = {}
    for beta in (1.0, 10.0):
        policy.config.rtc_config = SimpleNamespace(prefix_attention_schedule="LINEAR", max_guidance_weight=beta)
        rtc = policy.predict_action_chunk(batch, noise=noise, inference_delay=2, prev_chunk_left_over=leftover)
        errors[beta] = (rtc[:, :2] - 0.9).abs().mean().item()
        assert (rtc[:, -3:] - plain[:, -3:]).abs().max() < (rtc[:, :2] - plain[:, :2]).abs().max()
    assert errors[10.0] < errors[1.0] < (plain[:, :2] - 0.9).abs().mean().item()
    assert errors[10.0] < 0.05


def test_the_leftover_is_placed_at_the_current_step_with_observation_history():
    policy = tiny_policy(n_obs_steps=2).eval()
    state = torch.zeros(2, 2, 2)
    target, weights, beta = policy.rtc_inpainting(torch.ones(3, 2), 1, None, state)
    assert target.shape == (2, policy.config.horizon, 2) and beta == 10.0
    assert torch.all(target[:, 0] == 0) and torch.all(target[:, 1:4] == 1) and torch.all(target[:, 4:] == 0)
    assert weights[0] == 0 and weights[1] == 1 and torch.all(weights[4:] == 0)  # delay 1, horizon = 3 leftover rows


def test_bad_rtc_inputs_are_named():
    policy = tiny_policy().eval()
    batch = _stacked(policy)
    with pytest.raises(ValueError, match="needs prev_chunk_left_over"):
        policy.predict_action_chunk(batch, inference_delay=2)
    with pytest.raises(ValueError, match=r"prev_chunk_left_over must be \(L, A=2\)"):
        policy.predict_action_chunk(batch, inference_delay=1, prev_chunk_left_over=torch.zeros(4, 3))


def test_a_single_step_batch_plans_with_one_observation_step_only():
    one = tiny_policy(n_obs_steps=1).eval()
    step = step_observation(one.config, batch_size=1)
    assert one.predict_action_chunk(step).shape == (1, one.executable_steps, 2)
    two = tiny_policy(n_obs_steps=2).eval()
    with pytest.raises(ValueError, match="n_obs_steps=1"):
        two.predict_action_chunk(step_observation(two.config, batch_size=1))


def test_supports_rtc():
    assert tiny_policy().supports_rtc()


@pytest.mark.skipif(not HAS_CHUNK_INFERENCE, reason="LeRobot 0.6.1 has no chunk inference (lerobot.policies.chunk)")
def test_chunk_inference_spec_serves_the_executable_chunk_with_guided_rtc():
    from lerobot.inference.rtc import supports_rtc_inference, validate_local_chunk_policy
    from lerobot.policies.chunk import ExecutionMode

    policy = tiny_policy(n_obs_steps=1, horizon=16, n_action_steps=8)
    spec = policy.chunk_inference_spec()
    assert (spec.prediction_steps, spec.execution_steps) == (16, 8)
    assert ExecutionMode.RTC_GUIDED in spec.modes and spec.current_observation_only
    validate_local_chunk_policy(policy)
    assert supports_rtc_inference(policy)


@pytest.mark.skipif(not HAS_CHUNK_INFERENCE, reason="LeRobot 0.6.1 has no chunk inference (lerobot.policies.chunk)")
def test_chunk_inference_refuses_observation_history_and_the_episode_clock_with_the_fix():
    with pytest.raises(ValueError, match=r"n_obs_steps=2.*--inference.type=sync.*--policy.n_obs_steps=1"):
        tiny_policy(n_obs_steps=2).chunk_inference_spec()
    with pytest.raises(ValueError, match="episode_clock_fps"):
        tiny_policy(n_obs_steps=1, episode_clock_fps=10.0).chunk_inference_spec()


def test_chunk_inference_on_a_lerobot_without_it_names_the_fix(monkeypatch):
    from lerobot_tcfmp import compat

    monkeypatch.setattr(compat, "CHUNK_INFERENCE", False)  # LeRobot 0.6.1: no lerobot.policies.chunk
    with pytest.raises(RuntimeError, match=r"needs LeRobot >= 0.7.*--inference.type=sync"):
        tiny_policy(n_obs_steps=1).chunk_inference_spec()


@pytest.mark.parametrize("n_obs_steps", [1, 2])
def test_replacement_inpainting_plays_the_delayed_leftover_exactly(n_obs_steps):
    """`rtc_inpainting="replacement"`: the d actions that run while the chunk is computed come out as the leftover
    (whatever the guidance scale), the chunk beyond the execution horizon stays close to the plain one, and with no
    leftover the sampler is today's; an unknown method is refused by the config."""
    policy = tiny_policy(n_obs_steps=n_obs_steps, guidance_scale=3.0, num_inference_steps=10).eval()
    policy.config.rtc_inpainting = "replacement"
    batch, noise = _stacked(policy), torch.randn(2, policy.config.horizon, 2)
    plain = policy.predict_action_chunk(batch, noise=noise)
    torch.testing.assert_close(
        policy.predict_action_chunk(batch, noise=noise, prev_chunk_left_over=None), plain, rtol=0, atol=0
    )
    leftover = torch.linspace(-0.8, 0.8, 12).reshape(6, 2)
    policy.config.rtc_config = SimpleNamespace(prefix_attention_schedule="ZEROS", max_guidance_weight=10.0)
    rtc = policy.predict_action_chunk(batch, noise=noise, inference_delay=3, prev_chunk_left_over=leftover)
    torch.testing.assert_close(rtc[:, :3], leftover[:3].expand(2, -1, -1), rtol=0, atol=1e-5)
    assert not torch.allclose(rtc[:, 3:], plain[:, 3:])  # the rest follows the new prefix through the network
    with pytest.raises(ValueError, match="rtc_inpainting"):
        type(policy.config)(rtc_inpainting="paste")
