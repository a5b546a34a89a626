"""The observation and action queues of a receding-horizon policy (H_o observations in, H_a actions out)."""

from collections import deque

import torch
from torch import Tensor

from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE


def make_queues(config) -> dict[str, deque]:
    """Empty queues: H_o of each observation kind the config uses, H_a actions."""
    queues = {OBS_STATE: deque(maxlen=config.n_obs_steps), ACTION: deque(maxlen=config.n_action_steps)}
    if config.image_features:
        queues[OBS_IMAGES] = deque(maxlen=config.n_obs_steps)
    if config.env_state_feature:
        queues[OBS_ENV_STATE] = deque(maxlen=config.n_obs_steps)
    return queues


def queued_observations(queues: dict[str, deque]) -> dict[str, Tensor]:
    """The H_o queued observations, stacked on a time axis: (B, S, ...)."""
    return {k: torch.stack(list(q), dim=1) for k, q in queues.items() if k != ACTION}


def check_batch_size(queues: dict[str, deque], batch_size: int) -> None:
    queued = queues[OBS_STATE]
    if len(queued) > 0 and queued[-1].shape[0] != batch_size:
        raise ValueError(
            f"The batch size changed from {queued[-1].shape[0]} to {batch_size} within an episode: "
            "call `policy.reset()` when the environments are reset."
        )


def copy_queues(queues: dict[str, deque]) -> dict[str, deque]:
    """A copy of every queue (same maxlen, same tensors): restore it if a step fails half-way."""
    return {k: q.copy() for k, q in queues.items()}
