"""Pre/post-processors of SFP: LeRobot's default steps (rename -> batch -> device -> normalise; unnormalise)."""

from typing import Any

import torch

from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig


def make_sfp_pre_post_processors(
    config: SFPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    return make_default_pre_post_processors(config, dataset_stats)
