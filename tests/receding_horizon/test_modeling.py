"""RecedingHorizonPolicy.select_action (shared by TC-FMP and SFP): a call that fails, on bad input or
while generating, leaves the queues as they were, and the next valid call works."""

import pytest
import torch

from policy_helpers import TINY_POLICIES, queue_lengths, step_observation, tiny_config, tiny_policy


def test_failed_call_leaves_the_queues_and_the_next_valid_call_works():
    policy = tiny_policy()
    policy.eval()
    good = step_observation(policy.config, batch_size=1)
    policy.select_action(good)
    before = queue_lengths(policy)
    mixed = dict(good, **{"observation.environment_state": torch.rand(2, 16)})  # env batch 2, state batch 1
    with pytest.raises(ValueError, match="batch size 2 but `observation.state` has 1"):
        policy.select_action(mixed)
    assert queue_lengths(policy) == before
    assert policy.select_action(good).shape == (1, 2)


@pytest.mark.parametrize("kind", TINY_POLICIES)
def test_error_during_generation_restores_the_queues(kind, monkeypatch):
    policy = TINY_POLICIES[kind]()
    policy.eval()
    target = policy.model if kind == "sfp" else policy.inference_model

    def broken(*args, **kwargs):
        raise RuntimeError("out of memory")

    monkeypatch.setattr(target, "stream" if kind == "sfp" else "generate_actions", broken)
    with pytest.raises(RuntimeError, match="out of memory"):
        policy.select_action(step_observation(tiny_config()))
    assert queue_lengths(policy) == {k: 0 for k in policy._queues}
