"""`queues`: H_o observation queues per input kind and an H_a action queue, copies that do not share
state, observations stacked oldest first, and the batch-size check."""

from collections import deque

import pytest
import torch

from lerobot_tcfmp.queues import check_batch_size, copy_queues, make_queues, queued_observations

from policy_helpers import tiny_config

STATE, ENV, IMAGES, ACTION = "observation.state", "observation.environment_state", "observation.images", "action"


@pytest.mark.parametrize(
    ("overrides", "keys"),
    [
        ({"env_state": False}, {STATE, ACTION}),
        ({}, {STATE, ENV, ACTION}),
        ({"image": True, "env_state": False}, {STATE, IMAGES, ACTION}),
        ({"image": True}, {STATE, IMAGES, ENV, ACTION}),
    ],
)
def test_make_queues_has_one_queue_per_input_kind_and_the_horizons(overrides, keys):
    config = tiny_config(n_obs_steps=3, n_action_steps=5, **overrides)
    queues = make_queues(config)
    assert set(queues) == keys
    assert all(len(q) == 0 for q in queues.values())
    assert queues[ACTION].maxlen == 5
    assert all(q.maxlen == 3 for k, q in queues.items() if k != ACTION)


def test_copies_are_independent_but_share_the_tensors():
    queues = {STATE: deque([torch.zeros(1, 2)], maxlen=2), ACTION: deque(maxlen=4)}
    copy = copy_queues(queues)
    copy[STATE].append(torch.ones(1, 2))
    copy[ACTION].append(torch.ones(1, 2))
    assert len(queues[STATE]) == 1 and len(queues[ACTION]) == 0  # the original is unchanged
    assert copy[STATE].maxlen == 2 and copy[ACTION].maxlen == 4
    assert copy[STATE][0] is queues[STATE][0]  # a shallow copy: the queued tensors are not cloned


def test_queued_observations_are_stacked_oldest_first_without_actions():
    queues = make_queues(tiny_config(n_obs_steps=3))
    for step in range(4):  # 4 steps into a 3-long queue: steps 1, 2, 3 remain
        queues[STATE].append(torch.full((2, 2), float(step)))
        queues[ENV].append(torch.full((2, 16), float(step)))
    queues[ACTION].append(torch.zeros(2, 2))
    stacked = queued_observations(queues)
    assert set(stacked) == {STATE, ENV}
    assert stacked[STATE].shape == (2, 3, 2) and stacked[ENV].shape == (2, 3, 16)
    assert stacked[STATE][0, :, 0].tolist() == [1.0, 2.0, 3.0]


def test_batch_size_may_not_change_within_an_episode():
    queues = make_queues(tiny_config())
    check_batch_size(queues, 4)  # empty queues: any batch size
    queues[STATE].append(torch.zeros(2, 2))
    check_batch_size(queues, 2)
    with pytest.raises(ValueError, match=r"changed from 2 to 3.*policy.reset\(\)"):
        check_batch_size(queues, 3)
