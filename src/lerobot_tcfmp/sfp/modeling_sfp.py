"""Streaming Flow Policy (LeRobot type `sfp`): the actions are the flow's own trajectory.

Training: from each sample's action window take the n_action_steps + 1 actions from the current step,
xi = their piecewise-linear interpolant over tau in [0, 1]; draw tau ~ U[0, 1] and
a = xi(tau) + sigma0 exp(-k tau) eps; regress v(a, tau | obs) on xi'(tau) - k (a - xi(tau))
(`lerobot_tcfmp.flow.streaming`). Inference: encode the observations once, start from the action the
previous chunk ended at (from the robot state after a reset), and take Euler steps of
1 / n_action_steps in tau: each step's end point is the next action. One small-MLP pass per action
(times `integration_steps_per_action`), one observation encoding per chunk.

Shape letters: B batch, S = H_o observation steps, A action dim.
"""

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_tcfmp.flow import solvers, streaming
from lerobot_tcfmp.nn.embeddings import TimeEmbedding
from lerobot_tcfmp.nn.film_mlp import FiLMMLP
from lerobot_tcfmp.nn.observation import observation_encoder_from_config
from lerobot_tcfmp.receding_horizon.modeling import RecedingHorizonPolicy, check_action_chunk
from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig


class SFPPolicy(RecedingHorizonPolicy):
    """LeRobot shell of SFP: the streamed chunks and the chunk-to-chunk carry on top of the
    receding-horizon shell (queues, `select_action`, loss reduction, checked loading:
    `lerobot_tcfmp.receding_horizon`)."""

    config_class = SFPConfig
    name = "sfp"
    loss_name = "sfp_loss"
    # Where the last chunk's flow ended (B, A), the next chunk's start; None: start from the state.
    episode_attributes = ("_carry",)

    def __init__(self, config: SFPConfig, dataset_stats: dict | None = None, **kwargs):
        """`dataset_stats` (from `make_policy` in training) fixes the state -> action map of the first
        flow start, and with `start_from_state=false` an unset `start_action` (the dataset's mean action);
        a loaded checkpoint (`config.pretrained_path`) keeps both as saved, including an older one's start 0."""
        super().__init__(config)
        fresh = dataset_stats is not None and not config.pretrained_path
        if fresh and not config.start_from_state and config.start_action is None:
            config.start_action = mean_action(dataset_stats, config.normalization_mapping.get("ACTION"))
        self.model = SFPModel(config)
        if dataset_stats is not None:
            self.model.set_state_to_action_map(dataset_stats)

    def compute_losses(self, batch: dict) -> Tensor:
        """Streaming-flow loss per sample (B,)."""
        return self.model.compute_loss(batch)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict, start: Tensor | None = None, **kwargs) -> Tensor:
        """(B, H_a, A) actions from observations (B, S, ...), starting at `start` (B, A) (normalised
        action units) or at the current state."""
        obs = self._stack_images(batch, add_time_dim=True)
        actions, _ = self.model.stream(obs, start)
        return actions

    def plan_chunk(self, batch: dict, obs: dict[str, Tensor], **kwargs) -> Tensor:
        """Stream the next H_a actions (B, H_a, A) from where the last chunk ended, and carry the end."""
        actions, self._carry = self.model.stream(obs, self._carry)
        return actions


def mean_action(stats: dict, mode) -> tuple[float, ...]:
    """The dataset's mean action in normalised units: MIN_MAX 2 (mean - min) / (max - min) - 1, MEAN_STD 0,
    IDENTITY the mean itself. ValueError naming the fix for another mode or missing statistics."""
    mode = str(getattr(mode, "value", mode))
    try:
        mean = torch.as_tensor(stats[ACTION]["mean"], dtype=torch.float32)
        if mode == "MEAN_STD":
            return tuple(0.0 for _ in mean)
        if mode == "IDENTITY":
            return tuple(float(v) for v in mean)
        if mode == "MIN_MAX":
            a_min, a_max = (torch.as_tensor(stats[ACTION][k], dtype=torch.float32) for k in ("min", "max"))
            return tuple(float(v) for v in 2 * (mean - a_min) / (a_max - a_min).clamp_min(1e-8) - 1)
    except KeyError as e:
        raise ValueError(
            f"SFP's start_action defaults to the dataset's mean action, but the action statistics lack {e}: "
            "set --policy.start_action=[...] (normalised action units) or --policy.start_from_state=true."
        ) from e
    raise ValueError(
        f"SFP's default start_action (the dataset's mean action) supports MIN_MAX, MEAN_STD and IDENTITY action "
        f"normalisation, not {mode}: set --policy.start_action=[...] in normalised action units."
    )


class SFPModel(nn.Module):
    """The maths of SFP: observation encoding, the streaming-flow loss, Euler streaming of actions."""

    def __init__(self, config: SFPConfig):
        super().__init__()
        self.config = config
        action_dim = config.action_feature.shape[0]
        self.obs_encoder = observation_encoder_from_config(config)
        self.time_embedding = TimeEmbedding(config.time_embed_dim)
        self.velocity_net = FiLMMLP(
            in_dim=action_dim,
            cond_dim=self.obs_encoder.output_dim + config.time_embed_dim,
            out_dim=action_dim,
            hidden_dims=tuple(config.hidden_dims),
        )
        # Normalised state[:A] -> normalised action (identity until dataset statistics are given).
        self.register_buffer("state_to_action_scale", torch.ones(action_dim))
        self.register_buffer("state_to_action_offset", torch.zeros(action_dim))

    def set_state_to_action_map(self, stats: dict) -> None:
        """Fix the affine map between MIN_MAX-normalised state[:A] and action from the dataset stats."""
        a = self.state_to_action_scale.shape[0]
        try:
            s_min, s_max = (torch.as_tensor(stats[OBS_STATE][k], dtype=torch.float32)[:a] for k in ("min", "max"))
            a_min, a_max = (torch.as_tensor(stats[ACTION][k], dtype=torch.float32) for k in ("min", "max"))
        except KeyError:
            return  # no min/max statistics: keep the identity map
        s_range = (s_max - s_min).clamp_min(1e-8)
        a_range = (a_max - a_min).clamp_min(1e-8)
        # s = (s_n + 1) s_range / 2 + s_min;  a_n = 2 (s - a_min) / a_range - 1.
        self.state_to_action_scale.copy_(s_range / a_range)
        self.state_to_action_offset.copy_(s_range / a_range + 2 * (s_min - a_min) / a_range - 1)

    def velocity(self, a: Tensor, tau: Tensor, obs_cond: Tensor) -> Tensor:
        """v(a, tau | obs): a (B, A), tau (B,), obs_cond (B, D) -> (B, A)."""
        return self.velocity_net(a, torch.cat([obs_cond, self.time_embedding(tau)], dim=-1))

    def compute_loss(self, batch: dict[str, Tensor]) -> Tensor:
        """Per-sample loss (B,); samples whose trajectory point lies in the copy-padding are masked."""
        actions = batch[ACTION]
        check_action_chunk(actions, self.config.horizon)
        current = self.config.n_obs_steps - 1
        knots = actions[:, current : current + self.config.n_action_steps + 1]  # (B, H_a + 1, A)
        obs_cond = self.obs_encoder(batch)
        b = actions.shape[0]
        tau = torch.rand(b, device=actions.device, dtype=actions.dtype)
        xi, xi_dot = streaming.piecewise_linear(knots, tau)
        a = streaming.sample_conditional(
            xi, tau, self.config.sigma0, self.config.stabilization_gain, torch.randn_like(xi)
        )
        target = streaming.target_velocity(a, xi, xi_dot, self.config.stabilization_gain)
        loss = F.mse_loss(self.velocity(a, tau, obs_cond), target, reduction="none").mean(dim=-1)  # (B,)
        if "action_is_pad" in batch:
            pad = batch["action_is_pad"][:, current : current + self.config.n_action_steps + 1]
            seg = (tau * self.config.n_action_steps).floor().long().clamp(max=self.config.n_action_steps - 1)
            seg_pad = pad.gather(1, (seg + 1).unsqueeze(1)).squeeze(1)  # the segment's end is padding
            loss = loss * (~seg_pad).to(loss.dtype)
        return loss

    def start_point(self, obs: dict[str, Tensor], carry: Tensor | None) -> Tensor:
        if carry is not None:
            return carry
        state = obs[OBS_STATE][:, -1]  # (B, Ds), the current step
        a = self.state_to_action_scale.shape[0]
        if self.config.start_from_state:
            return state[:, :a] * self.state_to_action_scale + self.state_to_action_offset
        if self.config.start_action is None:  # a checkpoint saved before `start_action`: its old start, 0
            return torch.zeros(state.shape[0], a, device=state.device, dtype=state.dtype)
        start = torch.as_tensor(self.config.start_action, device=state.device, dtype=state.dtype)
        return start.expand(state.shape[0], a)

    def stream(self, obs: dict[str, Tensor], carry: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """Observations (B, S, ...) -> (the H_a actions (B, H_a, A), the flow's end point (B, A))."""
        obs_cond = self.obs_encoder(obs)
        a = self.start_point(obs, carry)
        expected = (obs_cond.shape[0], self.state_to_action_scale.shape[0])
        if tuple(a.shape) != expected:
            raise ValueError(f"The flow start must be (B, A) = {expected}, got {tuple(a.shape)}.")

        def velocity(x: Tensor, tau: Tensor) -> Tensor:  # solvers.VelocityFn: tau is 0-d
            return self.velocity(x, tau.expand(x.shape[0]), obs_cond)

        h_a = self.config.n_action_steps
        out = []
        for i in range(h_a):  # Euler from tau_i = i / H_a to tau_{i+1}, `integration_steps_per_action` steps
            out.append(a)  # a(tau_i): the action of step i
            a = solvers.integrate(
                velocity, a, self.config.integration_steps_per_action, "euler", t_start=i / h_a, t_end=(i + 1) / h_a
            )
        return torch.stack(out, dim=1), a
