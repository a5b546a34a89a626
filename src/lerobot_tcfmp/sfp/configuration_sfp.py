"""Configuration of the Streaming Flow Policy baseline (Jiang et al., CoRL 2025), LeRobot type `sfp`.

Same observations, horizons, image encoder and optimiser preset as TC-FMP, so the two differ only in
the method; no text. Our implementation: the velocity of one action is a FiLM MLP conditioned on the
encoded observation history and the flow time; the paper's own network and gains may differ.
"""

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim.schedulers import CosineAnnealingWithWarmupSchedulerConfig

from lerobot_tcfmp.config_checks import check_number, check_training_fields, report_config_errors
from lerobot_tcfmp.optim import FusedAdamWConfig


@PreTrainedConfig.register_subclass("sfp")
@dataclass
class SFPConfig(PreTrainedConfig):
    """Configuration for `SFPPolicy`.

    Inputs: "observation.state" (required; alone it is a state-only policy), optionally
    "observation.image*" and/or "observation.environment_state"; output "action".

    Args:
        n_obs_steps: H_o, observation steps the velocity is conditioned on.
        horizon: action frames loaded per training sample (from the oldest observation on); the
            trajectory uses the n_action_steps + 1 of them from the current step.
        n_action_steps: H_a, actions streamed from one observation before re-encoding it.
        drop_n_last_frames: frames at each episode end never used as a sample start.
        hidden_dims: widths of the FiLM MLP velocity network.
        time_embed_dim: width of the flow-time embedding.
        sigma0: std of the start distribution N(xi(0), sigma0^2), in normalised action units ([-1, 1]).
        stabilization_gain: k in v = xi' - k (a - xi); pulls samples back onto the demonstrated path.
        integration_steps_per_action: Euler steps between two streamed actions (1 network pass each).
        start_from_state: start each episode's flow at the current `observation.state[:action_dim]`
            mapped into action units (position-controlled robots: PushT's agent position); later
            chunks start where the previous one ended. False starts from the action mean (0).
        vision_* / crop_* / ...: the image encoder, as in TC-FMP's config.
        optimizer_*, scheduler_warmup_steps: AdamW preset and cosine schedule, as in TC-FMP's config.
    """

    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 8
    drop_n_last_frames: int = 7

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )

    vision_backbone: str = "resnet18"
    pretrained_backbone_weights: str | None = None
    use_group_norm: bool = True
    crop_shape: tuple[int, int] | None = (84, 84)
    crop_is_random: bool = True
    spatial_softmax_num_keypoints: int = 32
    use_separate_rgb_encoder_per_camera: bool = False

    hidden_dims: tuple[int, ...] = (256, 256, 256)
    time_embed_dim: int = 64
    sigma0: float = 0.1
    stabilization_gain: float = 2.0
    integration_steps_per_action: int = 1
    start_from_state: bool = True

    optimizer_lr: float = 1e-4
    optimizer_betas: tuple[float, float] = (0.95, 0.999)
    optimizer_eps: float = 1e-8
    optimizer_weight_decay: float = 1e-6
    optimizer_grad_clip_norm: float = 10.0
    scheduler_warmup_steps: int = 500

    def __post_init__(self):
        super().__post_init__()
        report_config_errors(self._validate, "SFPConfig")

    def _validate(self) -> None:
        """Every numeric field's range and the combinations that cannot work (ValueError naming the field)."""
        check_training_fields(self)
        check_number("sigma0", self.sigma0, low=0)
        check_number("stabilization_gain", self.stabilization_gain, low=0)
        if self.n_obs_steps < 1:
            raise ValueError(f"`n_obs_steps` must be >= 1, got {self.n_obs_steps}.")
        if self.n_action_steps < 1 or self.n_obs_steps + self.n_action_steps > self.horizon:
            raise ValueError(
                f"SFP needs n_action_steps + 1 actions from the current step: `n_action_steps` must be in "
                f"[1, horizon - n_obs_steps] = [1, {self.horizon - self.n_obs_steps}], got {self.n_action_steps}."
            )
        if not self.hidden_dims or min(self.hidden_dims) < 1:
            raise ValueError(f"`hidden_dims` needs at least one positive width, got {self.hidden_dims}.")
        if self.time_embed_dim % 2 != 0 or self.time_embed_dim < 4:
            raise ValueError(f"`time_embed_dim` must be even and >= 4, got {self.time_embed_dim}.")
        if self.integration_steps_per_action < 1:
            raise ValueError(
                f"`integration_steps_per_action` must be >= 1, got {self.integration_steps_per_action}."
            )
        if self.pretrained_backbone_weights and self.use_group_norm:
            raise ValueError(
                "`use_group_norm=true` replaces BatchNorm and would ruin pretrained weights: with "
                "`pretrained_backbone_weights` set, pass `--policy.use_group_norm=false`."
            )

    def get_optimizer_preset(self) -> FusedAdamWConfig:
        return FusedAdamWConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            eps=self.optimizer_eps,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineAnnealingWithWarmupSchedulerConfig:
        return CosineAnnealingWithWarmupSchedulerConfig(num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        if self.robot_state_feature is None:
            raise ValueError(
                f"SFP needs `observation.state` among the inputs; got {sorted(self.input_features)}. Record or "
                "rename the state as `observation.state` (lerobot-train `--rename_map`)."
            )
        if self.action_feature is None:
            raise ValueError("SFP needs an `action` output feature.")
        if self.start_from_state and self.robot_state_feature.shape[0] < self.action_feature.shape[0]:
            raise ValueError(
                f"`start_from_state=true` maps observation.state[:{self.action_feature.shape[0]}] to the action, "
                f"but the state has {self.robot_state_feature.shape[0]} dims: set `--policy.start_from_state=false`."
            )
        shapes = {ft.shape for ft in self.image_features.values()}
        if len(shapes) > 1:
            raise ValueError(f"All cameras must have one shape, got {sorted(shapes)}.")

    @property
    def observation_delta_indices(self) -> list:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list:
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        return None
