"""RGB image encoder: ResNet trunk -> spatial-softmax keypoints -> linear features (Diffusion Policy's)."""

import torch
import torchvision
from torch import Tensor, nn

from lerobot.policies.diffusion.modeling_diffusion import SpatialSoftmax


def batchnorm_to_groupnorm(module: nn.Module, channels_per_group: int = 16) -> nn.Module:
    """Replace every `BatchNorm2d` below `module` in place by a `GroupNorm` of `channels_per_group` channels per
    group (Diffusion Policy's from-scratch trunk); the module names, hence the state-dict keys, stay the same."""
    for name, child in module.named_children():
        if isinstance(child, nn.BatchNorm2d):
            groups = child.num_features // channels_per_group
            setattr(module, name, nn.GroupNorm(num_groups=groups, num_channels=child.num_features))
        else:
            batchnorm_to_groupnorm(child, channels_per_group)
    return module


class ResNetKeypointEncoder(nn.Module):
    """Encodes (B, C, H, W) images in [0, 1] (already normalised) into (B, 2 * num_keypoints) features.

    Random crop in training, centre crop in eval mode. From scratch with GroupNorm by default; with
    torchvision `pretrained_weights` BatchNorm is kept and the trunk may be frozen.
    """

    def __init__(
        self,
        image_shape: tuple[int, int, int],
        backbone: str = "resnet18",
        pretrained_weights: str | None = None,
        use_group_norm: bool = True,
        freeze_backbone: bool = False,
        crop_shape: tuple[int, int] | None = (84, 84),
        crop_is_random: bool = True,
        num_keypoints: int = 32,
    ):
        super().__init__()
        if crop_shape is not None:
            self.center_crop = torchvision.transforms.CenterCrop(tuple(crop_shape))
            self.train_crop = (
                torchvision.transforms.RandomCrop(tuple(crop_shape)) if crop_is_random else self.center_crop
            )
        else:
            self.center_crop = self.train_crop = None

        trunk = getattr(torchvision.models, backbone)(weights=pretrained_weights)
        self.backbone = nn.Sequential(*list(trunk.children())[:-2])  # drop avgpool and fc
        if use_group_norm:
            batchnorm_to_groupnorm(self.backbone)
        self.freeze_backbone = freeze_backbone
        if freeze_backbone:
            self.backbone.requires_grad_(False)

        h, w = crop_shape if crop_shape is not None else image_shape[1:]
        with torch.no_grad():
            feature_map_shape = self.backbone(torch.zeros(1, image_shape[0], h, w)).shape[1:]
        self.pool = SpatialSoftmax(tuple(feature_map_shape), num_kp=num_keypoints)
        self.feature_dim = 2 * num_keypoints
        self.out = nn.Sequential(nn.Linear(self.feature_dim, self.feature_dim), nn.ReLU())

    def train(self, mode: bool = True):
        super().train(mode)
        if self.freeze_backbone:
            self.backbone.eval()  # frozen BatchNorm statistics stay fixed
        return self

    def forward(self, x: Tensor) -> Tensor:
        """(B, C, H, W) -> (B, feature_dim)."""
        if self.center_crop is not None:
            x = self.train_crop(x) if self.training else self.center_crop(x)
        keypoints = self.pool(self.backbone(x))  # (B, K, 2)
        return self.out(torch.flatten(keypoints, start_dim=1))
