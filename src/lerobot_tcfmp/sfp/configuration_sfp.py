"""Configuration of the Streaming Flow Policy baseline (Jiang et al., CoRL 2025), LeRobot type `sfp`.

Same observations, horizons, image encoder and optimiser preset as TC-FMP
(`lerobot_tcfmp.receding_horizon.configuration`), so the two differ only in the method; no text. Our
implementation: the velocity of one action is a FiLM MLP conditioned on the encoded observation
history and the flow time; the paper's own network and gains may differ.
"""

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_tcfmp.config_checks import check_number, check_positive_ints
from lerobot_tcfmp.receding_horizon.configuration import RecedingHorizonConfig


@PreTrainedConfig.register_subclass("sfp")
@dataclass
class SFPConfig(RecedingHorizonConfig):
    """Configuration for `SFPPolicy`.

    Inputs and the shared fields (horizons, normalisation, image encoder, optimiser preset) are those of
    `RecedingHorizonConfig`.

    Args:
        horizon: action frames loaded per training sample (from the oldest observation on); the
            trajectory uses the n_action_steps + 1 of them from the current step.
        n_action_steps: H_a, actions streamed from one observation before re-encoding it; at most
            horizon - n_obs_steps.
        hidden_dims: widths of the FiLM MLP velocity network.
        time_embed_dim: width of the flow-time embedding.
        sigma0: std of the start distribution N(xi(0), sigma0^2), in normalised action units ([-1, 1]).
        stabilization_gain: k in v = xi' - k (a - xi); pulls samples back onto the demonstrated path.
        integration_steps_per_action: Euler steps between two streamed actions (1 network pass each).
        start_from_state: start each episode's flow at the current `observation.state[:action_dim]`
            mapped into action units (position-controlled robots: PushT's agent position); later
            chunks start where the previous one ended. False starts from `start_action`.
        start_action: with `start_from_state=false`, the first chunk's start in normalised action units;
            None = the dataset's mean action, set from the dataset statistics when the policy is built for
            training (and saved with the config). Checkpoints saved before this field start from 0, the
            middle of each MIN_MAX range, which is not the mean: for the insertion's rotation entries
            (0.98..1, mean ~1) it is far off the demonstrated actions.
    """

    policy_label = "SFP"

    hidden_dims: tuple[int, ...] = (256, 256, 256)
    time_embed_dim: int = 64
    sigma0: float = 0.1
    stabilization_gain: float = 2.0
    integration_steps_per_action: int = 1
    start_from_state: bool = True
    start_action: tuple[float, ...] | None = None

    def _validate(self) -> None:
        """Every numeric field's range and the combinations that cannot work (ValueError naming the field)."""
        super()._validate()
        check_number("sigma0", self.sigma0, low=0)
        check_number("stabilization_gain", self.stabilization_gain, low=0)
        check_number("time_embed_dim", self.time_embed_dim, low=4, integer=True)
        check_number("integration_steps_per_action", self.integration_steps_per_action, low=1, integer=True)
        check_positive_ints("hidden_dims", self.hidden_dims)
        if self.n_action_steps < 1 or self.n_obs_steps + self.n_action_steps > self.horizon:
            raise ValueError(
                f"SFP needs n_action_steps + 1 actions from the current step: `n_action_steps` must be in "
                f"[1, horizon - n_obs_steps] = [1, {self.horizon - self.n_obs_steps}], got {self.n_action_steps}."
            )
        if self.time_embed_dim % 2 != 0 or self.time_embed_dim < 4:
            raise ValueError(f"`time_embed_dim` must be even and >= 4, got {self.time_embed_dim}.")

    def validate_features(self) -> None:
        super().validate_features()
        if self.start_action is not None and len(self.start_action) != self.action_feature.shape[0]:
            raise ValueError(
                f"`start_action` has {len(self.start_action)} values but the action has "
                f"{self.action_feature.shape[0]} dims: give one per action dim, or null for the dataset's mean."
            )
        if self.start_from_state and self.robot_state_feature.shape[0] < self.action_feature.shape[0]:
            raise ValueError(
                f"`start_from_state=true` maps observation.state[:{self.action_feature.shape[0]}] to the action, "
                f"but the state has {self.robot_state_feature.shape[0]} dims: set `--policy.start_from_state=false`."
            )
