"""The LeRobot policy shell shared by TC-FMP and SFP: a receding-horizon policy.

Both policies encode the last H_o observations, produce a chunk of H_a actions and execute it before
encoding the observations again. `RecedingHorizonPolicy` holds what that takes and what LeRobot asks
of a policy: the observation and action queues (`lerobot_tcfmp.queues`), the checks of a control
step (`lerobot_tcfmp.step_inputs`) and the roll-back of a step that fails, `select_action`, `reset`,
the loss reduction of `forward`, the optimiser parameters and strict checkpoint loading
(`lerobot_tcfmp.checkpoint`). A policy adds its network as `self.model`, the per-sample training
loss (`compute_losses`), one chunk of actions from the queued observations (`plan_chunk`) and
`predict_action_chunk`.

Shape letters: B batch, S = H_o observation steps, T = horizon, A action dim.
"""

import abc
from collections import deque
from typing import ClassVar

import torch
from torch import Tensor, nn

from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.utils import populate_queues
from lerobot.utils.constants import ACTION

from lerobot_tcfmp.checkpoint import CheckedLoadingMixin
from lerobot_tcfmp.nn.observation import stack_cameras
from lerobot_tcfmp.queues import copy_queues, make_queues, queued_observations
from lerobot_tcfmp.receding_horizon.configuration import RecedingHorizonConfig
from lerobot_tcfmp.step_inputs import check_actions_finite, prepare_step_inputs


def check_action_chunk(actions: Tensor, horizon: int) -> None:
    """Raise a ValueError unless a training batch's actions are (B, horizon, A); the models' losses
    call it first."""
    if actions.ndim != 3 or actions.shape[1] != horizon:
        raise ValueError(f"`{ACTION}` must be (B, horizon={horizon}, A), got {tuple(actions.shape)}.")


class RecedingHorizonPolicy(CheckedLoadingMixin, PreTrainedPolicy):
    """Queues, control steps, training loss and checkpoint loading of a policy that plans H_a actions
    from H_o observations; subclass it with `config_class`, `name`, `loss_name`,
    a `model` and the abstract methods."""

    # `PreTrainedPolicy.__init_subclass__` requires both on every subclass; this base is never registered.
    config_class = RecedingHorizonConfig
    name = "receding_horizon"
    # Key of the loss in the log dict of `forward` (logged by lerobot-train).
    loss_name: ClassVar[str] = "loss"
    # Attributes of the episode besides the queues: None after `reset`, restored when a step fails.
    episode_attributes: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: RecedingHorizonConfig):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self._queues: dict[str, deque] = {}
        self.reset()

    def get_optim_params(self) -> list[nn.Parameter]:
        """The trainable parameters of `self.model` (LeRobot's abstract method says `dict`; a list of
        parameters is what `OptimizerConfig.build` takes)."""
        return [p for p in self.model.parameters() if p.requires_grad]

    def reset(self) -> None:
        """Clear the observation and action queues and the episode's state; call on every `env.reset()`."""
        self._queues = make_queues(self.config)
        self._episode_step = 0  # `select_action` calls since the reset: the env step of the current observation
        for attribute in self.episode_attributes:
            setattr(self, attribute, None)

    def forward(self, batch: dict, reduction: str = "mean") -> tuple[Tensor, dict]:
        """Training loss of a batch: the mean of `compute_losses`, or the (B,) losses with
        reduction="none" (lerobot-train's `--sample_weighting`), and a log dict {loss_name: mean loss}.

        Batch: observation.state (B, S, Ds); optionally observation.image* (B, S, C, H, W) and/or
        observation.environment_state (B, S, De); action (B, T, A); action_is_pad (B, T); whatever else
        the policy reads (TC-FMP: task, a list of B strings).
        """
        losses = self.compute_losses(self._stack_images(batch, add_time_dim=self.config.n_obs_steps == 1))
        info = {self.loss_name: losses.mean().item()}
        if reduction == "none":
            return losses, info
        if reduction != "mean":
            raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}.")
        return losses.mean(), info

    @torch.no_grad()
    def select_action(self, batch: dict, **kwargs) -> Tensor:
        """(B, A) action for the current step: a new chunk of H_a actions every H_a steps (receding horizon).

        Observations are (B, ...) for one step; `kwargs` go to `plan_chunk`. Inputs are checked (shape,
        batch size, dtype, NaN/inf; `lerobot_tcfmp.step_inputs`) before anything is queued, and a call
        that fails leaves the queues and the episode's state as they were.
        """
        batch = prepare_step_inputs(batch, self.config, self._queues, self._dtype())
        step_batch = self._stack_images(batch, add_time_dim=False)
        saved_queues = copy_queues(self._queues)
        saved_attributes = {a: getattr(self, a) for a in self.episode_attributes}
        saved_attributes["_episode_step"] = self._episode_step
        try:
            # The env pipeline carries an `action: None` entry: never queue it as an action.
            self._queues = populate_queues(self._queues, step_batch, exclude_keys=[ACTION])
            if len(self._queues[ACTION]) == 0:
                actions = self.plan_chunk(batch, queued_observations(self._queues), **kwargs)  # (B, H_a, A)
                check_actions_finite(actions, self.config.policy_label)
                self._queues[ACTION].extend(actions.transpose(0, 1))  # H_a tensors of (B, A)
        except BaseException:
            self._queues = saved_queues
            for attribute, value in saved_attributes.items():
                setattr(self, attribute, value)
            raise
        self._episode_step += 1
        return self._queues[ACTION].popleft()

    @abc.abstractmethod
    def compute_losses(self, batch: dict) -> Tensor:
        """Per-sample training loss (B,) of a batch as `forward` describes, cameras stacked as
        observation.images (B, S, N, C, H, W)."""

    @abc.abstractmethod
    def plan_chunk(self, batch: dict, obs: dict[str, Tensor], **kwargs) -> Tensor:
        """The next H_a actions (B, H_a, A) from the queued observations `obs` (B, S, ...); `batch` is
        the current step's checked input (for anything besides observations, e.g. the instruction)."""

    def _stack_images(self, batch: dict, add_time_dim: bool) -> dict:
        """Add observation.images = the cameras stacked on a camera axis: (B, [S,] N, C, H, W)."""
        return stack_cameras(batch, self.config.image_features, add_time_dim)

    def _dtype(self) -> torch.dtype:
        return next(self.model.parameters()).dtype
