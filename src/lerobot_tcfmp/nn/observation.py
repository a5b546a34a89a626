"""Observation history encoder: proprioception [+ ResNet keypoint features per camera] [+ environment state]."""

import einops
import torch
from torch import Tensor, nn

from lerobot.utils.constants import OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from lerobot_tcfmp.nn.vision import ResNetKeypointEncoder


def stack_cameras(batch: dict, image_keys, add_time_dim: bool) -> dict:
    """A shallow copy of `batch` with observation.images = the cameras stacked on a camera axis,
    (B, [S,] N, C, H, W); `add_time_dim` adds S = 1 to single-step (B, C, H, W) images. No cameras: `batch`."""
    image_keys = list(image_keys)
    if not image_keys:
        return batch
    missing = [k for k in image_keys if k not in batch]
    if missing:
        raise KeyError(f"Missing camera(s) {missing} in the batch; the policy was configured with them.")
    batch = dict(batch)  # never modify the caller's batch
    images = [batch[k].unsqueeze(1) if add_time_dim and batch[k].ndim == 4 else batch[k] for k in image_keys]
    batch[OBS_IMAGES] = torch.stack(images, dim=-4)
    return batch


class ObservationEncoder(nn.Module):
    """(B, S, ...) observations -> (B, S * step_dim) features, S = n_obs_steps.

    Reads `observation.state` (B, S, Ds), optionally `observation.images` (B, S, N, C, H, W) (one shared
    encoder, or one per camera) and `observation.environment_state` (B, S, De).
    """

    def __init__(
        self,
        state_dim: int,
        n_obs_steps: int,
        env_state_dim: int | None = None,
        image_shape: tuple[int, int, int] | None = None,
        n_cameras: int = 0,
        separate_encoder_per_camera: bool = False,
        **image_encoder_kwargs,
    ):
        super().__init__()
        self.n_obs_steps = n_obs_steps
        self.separate = separate_encoder_per_camera
        self.use_env_state = env_state_dim is not None
        step_dim = self.state_and_env_dim = state_dim + (env_state_dim or 0)
        self.rgb_encoder = None
        if n_cameras:
            if separate_encoder_per_camera:
                self.rgb_encoder = nn.ModuleList(
                    ResNetKeypointEncoder(image_shape, **image_encoder_kwargs) for _ in range(n_cameras)
                )
                step_dim += self.rgb_encoder[0].feature_dim * n_cameras
            else:
                self.rgb_encoder = ResNetKeypointEncoder(image_shape, **image_encoder_kwargs)
                step_dim += self.rgb_encoder.feature_dim * n_cameras
        self.output_dim = step_dim * n_obs_steps

    @property
    def image_feature_dim(self) -> int:
        """Width of one observation step's image features (all cameras); 0 without cameras."""
        return self.output_dim // self.n_obs_steps - self.state_and_env_dim

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        return self.encode(batch)[0]

    def encode(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor | None]:
        """(B, S * step_dim) features, and the image part of them per step, (B, S, image_feature_dim) (None
        without cameras), for a head that reads the image features alone."""
        state = batch[OBS_STATE]
        if state.ndim != 3 or state.shape[1] != self.n_obs_steps:
            raise ValueError(
                f"`{OBS_STATE}` must be (B, n_obs_steps={self.n_obs_steps}, D), got {tuple(state.shape)}. "
                "With a LeRobot dataset this comes from `observation_delta_indices`."
            )
        b, s = state.shape[:2]
        feats = [state]
        img = None
        if self.rgb_encoder is not None:
            images = batch[OBS_IMAGES]
            if self.separate:
                per_cam = einops.rearrange(images, "b s n ... -> n (b s) ...")
                img = torch.cat([enc(x) for enc, x in zip(self.rgb_encoder, per_cam, strict=True)])
                img = einops.rearrange(img, "(n b s) d -> b s (n d)", b=b, s=s)
            else:
                img = self.rgb_encoder(einops.rearrange(images, "b s n ... -> (b s n) ..."))
                img = einops.rearrange(img, "(b s n) d -> b s (n d)", b=b, s=s)
            feats.append(img)
        if self.use_env_state:
            feats.append(batch[OBS_ENV_STATE])
        return torch.cat(feats, dim=-1).flatten(start_dim=1), img


def observation_encoder_from_config(config) -> ObservationEncoder:
    """The encoder a policy config describes (`RecedingHorizonConfig`: TCFMPConfig, SFPConfig)."""
    image_kwargs = {}
    if config.image_features:
        image_kwargs = {
            "image_shape": next(iter(config.image_features.values())).shape,
            "n_cameras": len(config.image_features),
            "separate_encoder_per_camera": config.use_separate_rgb_encoder_per_camera,
            "backbone": config.vision_backbone,
            "width": config.vision_backbone_width,
            "pretrained_weights": config.pretrained_backbone_weights,
            "use_group_norm": config.use_group_norm,
            "freeze_backbone": config.freeze_backbone,
            "crop_shape": config.crop_shape,
            "crop_is_random": config.crop_is_random,
            "num_keypoints": config.spatial_softmax_num_keypoints,
        }
    return ObservationEncoder(
        state_dim=config.robot_state_feature.shape[0],
        n_obs_steps=config.n_obs_steps,
        env_state_dim=config.env_state_feature.shape[0] if config.env_state_feature else None,
        **image_kwargs,
    )
