"""The benchmark's policy flags parse into the configs LeRobot builds (draccus, no training)."""

import draccus

from lerobot.configs.types import NormalizationMode
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

from lerobot_tcfmp.benchmarking.runs import policy_flags

HORIZONS = {"n_obs_steps": 16, "horizon": 24, "n_action_steps": 4}


def _diffusion_config() -> DiffusionConfig:
    flags = policy_flags("diffusion", None, [32, 64], HORIZONS, 10, [64], crop_shape=None, instruction=None)
    policy = [f for f in flags if f.startswith("--policy.") and not f.startswith("--policy.type=")]
    args = [f.replace("--policy.", "--", 1) for f in policy]
    return draccus.parse(DiffusionConfig, args=args)


def test_diffusion_normalises_environment_state():
    # LeRobot's default mapping has no ENV entry, so its normaliser would pass environment_state raw.
    assert "ENV" not in DiffusionConfig().normalization_mapping
    cfg = _diffusion_config()
    assert cfg.normalization_mapping["ENV"] is NormalizationMode.MIN_MAX
    assert cfg.normalization_mapping["STATE"] is NormalizationMode.MIN_MAX
    assert cfg.normalization_mapping["ACTION"] is NormalizationMode.MIN_MAX
    assert cfg.normalization_mapping["VISUAL"] is NormalizationMode.MEAN_STD
    assert (cfg.n_obs_steps, cfg.horizon, cfg.n_action_steps) == (16, 24, 4)
    assert cfg.noise_scheduler_type == "DDIM" and cfg.num_inference_steps == 10
