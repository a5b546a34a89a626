"""Pre/post-processors of TC-FMP: LeRobot's default steps (the normaliser also knows `supervision_features`).

Pre: rename observations -> add batch dim -> device -> normalise (MIN_MAX state/action, MEAN_STD
images). Post: unnormalise actions -> CPU. The instruction (`task`) passes through untouched and is
embedded inside the policy, so lerobot-eval's overrides of `device_processor` and
`rename_observations_processor` and fine-tuning's normaliser overrides all apply.
"""

from typing import Any

import torch

from lerobot.processor import (
    NormalizerProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    make_default_pre_post_processors,
)

from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig


def make_tcfmp_pre_post_processors(
    config: TCFMPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    pre, post = make_default_pre_post_processors(config, dataset_stats)
    if config.supervision_features:  # training targets that are no input are normalised like the inputs
        for step in pre.steps:
            if isinstance(step, NormalizerProcessorStep):
                step.features = {**step.features, **config.supervision_features}
    return pre, post
