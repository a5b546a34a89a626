"""Tiny TC-FMP and SFP configs, policies and batches for fast CPU tests (shared by tests/tcfmp, tests/sfp,
tests/receding_horizon, tests/policy and the top-level module tests)."""

from pathlib import Path

import numpy as np
import torch

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import make_pre_post_processors

from lerobot_tcfmp.nn.text import CachedTextEncoder
from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig
from lerobot_tcfmp.sfp.modeling_sfp import SFPPolicy
from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

TEXT_DIM = 8


def tiny_config(image: bool = False, env_state: bool = True, **overrides) -> TCFMPConfig:
    inputs = {"observation.state": PolicyFeature(FeatureType.STATE, (2,))}
    if image:
        inputs["observation.image"] = PolicyFeature(FeatureType.VISUAL, (3, 32, 32))
    if env_state:
        inputs["observation.environment_state"] = PolicyFeature(FeatureType.ENV, (16,))
    kwargs = dict(
        input_features=inputs,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
        down_dims=(16, 32),
        n_groups=4,
        time_embed_dim=16,
        crop_shape=(28, 28) if image else None,
        text_embed_dim=TEXT_DIM,
        device="cpu",
        push_to_hub=False,
    )
    kwargs.update(overrides)
    return TCFMPConfig(**kwargs)


class CountingEncode:
    """A deterministic fake sentence encoder (hash-seeded vectors) that counts its calls."""

    def __init__(self, dim: int = TEXT_DIM):
        self.dim = dim
        self.calls: list[list[str]] = []

    def __call__(self, texts: list[str]) -> np.ndarray:
        self.calls.append(list(texts))
        out = []
        for t in texts:
            rng = np.random.default_rng(sum(map(ord, t)) + 7 * len(t))
            out.append(rng.standard_normal(self.dim).astype(np.float32))
        return np.stack(out)


def with_fake_text(policy):
    """`policy` with its sentence encoder (if any) replaced by a `CountingEncode` (`policy.fake_encode`):
    no model loading."""
    if getattr(policy, "text_encoder", None) is not None:
        encode = CountingEncode(policy.config.text_embed_dim)
        policy.text_encoder = CachedTextEncoder(lambda: encode, policy.config.text_embed_dim)
        policy.fake_encode = encode
    return policy


def tiny_policy(fake_text: bool = True, **config_overrides) -> TCFMPPolicy:
    torch.manual_seed(0)
    policy = TCFMPPolicy(tiny_config(**config_overrides))
    return with_fake_text(policy) if fake_text else policy


def step_observation(config: TCFMPConfig, batch_size: int = 1, task: str | None = "Push the block to goal zone."):
    obs = {"observation.state": torch.rand(batch_size, 2)}
    if "observation.environment_state" in config.input_features:
        obs["observation.environment_state"] = torch.rand(batch_size, 16)
    if "observation.image" in config.input_features:
        obs["observation.image"] = torch.rand(batch_size, 3, 32, 32)
    if task is not None:
        obs["task"] = [task] * batch_size
    return obs


def training_batch(config: TCFMPConfig, batch_size: int = 4, tasks: list[str] | None = None):
    s, t = config.n_obs_steps, config.horizon
    batch = {
        "observation.state": torch.rand(batch_size, s, 2),
        "action": torch.rand(batch_size, t, 2) * 2 - 1,
        "action_is_pad": torch.zeros(batch_size, t, dtype=torch.bool),
        "task": tasks or ["Push the block to goal zone."] * batch_size,
    }
    if "observation.environment_state" in config.input_features:
        batch["observation.environment_state"] = torch.rand(batch_size, s, 16)
    if "observation.image" in config.input_features:
        batch["observation.image"] = torch.rand(batch_size, s, 3, 32, 32)
    return batch


def tiny_sfp_config(image: bool = False, **overrides) -> SFPConfig:
    """An SFP config at test widths: state + a 32 x 32 camera (`image`) or the 16-D environment state."""
    inputs = {"observation.state": PolicyFeature(FeatureType.STATE, (2,))}
    if image:
        inputs["observation.image"] = PolicyFeature(FeatureType.VISUAL, (3, 32, 32))
    else:
        inputs["observation.environment_state"] = PolicyFeature(FeatureType.ENV, (16,))
    kwargs = dict(
        input_features=inputs,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
        hidden_dims=(32, 32),
        time_embed_dim=16,
        crop_shape=(28, 28) if image else None,
        device="cpu",
        push_to_hub=False,
    )
    kwargs.update(overrides)
    return SFPConfig(**kwargs)


def tiny_sfp(**overrides) -> SFPPolicy:
    """A seeded state + environment-state SFP policy (hidden widths 16), fed by `step_observation(tiny_config())`."""
    torch.manual_seed(0)
    return SFPPolicy(tiny_sfp_config(**{"hidden_dims": (16, 16), **overrides}))


# Both policies, for tests of what they share (receding_horizon, step_inputs).
TINY_POLICIES = {"tcfmp": lambda: tiny_policy(), "sfp": tiny_sfp}


def queue_lengths(policy) -> dict[str, int]:
    return {k: len(q) for k, q in policy._queues.items()}


def tiny_image_checkpoint(folder: Path, n_obs_steps: int, known_instructions: list[str] | None = None) -> Path:
    """An untrained TC-FMP for PushT's sim robot (agent position + 96 x 96 camera), with its processors; with
    `known_instructions`, it knows them (their embeddings by the real sentence encoder), so the guard checks."""
    cfg = TCFMPConfig(
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (2,)),
            "observation.image": PolicyFeature(FeatureType.VISUAL, (3, 96, 96)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
        n_obs_steps=n_obs_steps,
        down_dims=(16, 32),
        n_groups=4,
        time_embed_dim=16,
        num_inference_steps=2,
        device="cpu",
        push_to_hub=False,
        known_instructions=list(known_instructions or []),
    )
    torch.manual_seed(0)
    policy = TCFMPPolicy(cfg)
    policy.known_embeddings()  # fills the stored embeddings (no-op without known instructions)
    stats = {  # PushT's 512 x 512 workspace for the agent and the action; images about mid-grey
        "observation.state": {"min": torch.zeros(2), "max": torch.full((2,), 512.0)},
        "action": {"min": torch.zeros(2), "max": torch.full((2,), 512.0)},
        "observation.image": {"mean": torch.full((3, 1, 1), 0.5), "std": torch.full((3, 1, 1), 0.25)},
    }
    preprocessor, postprocessor = make_pre_post_processors(cfg, dataset_stats=stats)
    for part in (policy, preprocessor, postprocessor):
        part.save_pretrained(folder)
    return folder
