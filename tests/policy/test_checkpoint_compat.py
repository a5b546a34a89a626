"""Checkpoints written by an earlier version of the code load and act the same.

tests/fixtures/checkpoints/ holds a tiny TC-FMP and a tiny SFP checkpoint (weights, config.json and
processors) with the outputs they gave when `tests/make_tiny_checkpoints.py` wrote them.
Everything here goes through LeRobot's registry, as `--policy.path=...` does: the policy class by
`config.json`'s `type`, the processors from the checkpoint's files. Outputs must match to
1e-5 of their largest magnitude (normalised units or raw actions in pixels): a different thread count
changes the rounding of sums (measured: up to 1.8e-4 pixels on actions of a few hundred pixels with one
thread instead of two), while a changed weight, layer or ordering moves them by orders of magnitude more.
"""

import importlib.util
import json
from pathlib import Path

import draccus
import pytest
import torch
from safetensors.torch import load_file

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

pytestmark = pytest.mark.lerobot_cli  # also run under LeRobot 0.6.1 in CI

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
_spec = importlib.util.spec_from_file_location("make_tiny_checkpoints", FIXTURES.parent / "make_tiny_checkpoints.py")
fixture = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fixture)

# Config fields added since the fixtures were written: absent from their config.json, so they load
# with their defaults.
ADDED_FIELDS: dict[str, set[str]] = {
    "tcfmp": {
        "noise_temperature",
        "episode_clock_fps",
        "episode_clock_embed_dim",
        # issue 45: the instructions
        "instruction_paraphrases",
        "text_embedding_noise",
        "known_instructions",
        "known_instruction_tasks",
        "instruction_mapping",
        "instruction_guard",
        "instruction_guard_threshold",
        # issue 44: where the flow time is sampled in training and stepped at inference
        "time_grid",
        "time_grid_power",
        "time_grid_jump",
        "time_sampling",
        "time_sampling_beta",
        "time_sampling_logit_normal",
        # issue 43: the image encoder's width, and its supervision by the environment state
        "vision_backbone_width",
        "env_state_supervision_weight",
        "supervision_features",
        # issue 44: the few-pass student's teacher
        "distill_teacher",
        "distill_teacher_steps",
        "distill_teacher_time_grid",
        "distill_loss_on_executed",
        # issue 46: RTC by action conditioning
        "rtc_prefix_max_delay",
        "rtc_inpainting",
    },
    "sfp": {"freeze_backbone", "start_action", "vision_backbone_width"},
}
POLICY_CLASS_NAMES = {"tcfmp": "TCFMPPolicy", "sfp": "SFPPolicy"}
LEROBOT_07_FIELDS = {"dtype", "trust_remote_code"}  # PreTrainedConfig fields new in LeRobot 0.7


def _load(policy_type: str):
    ckpt = fixture.checkpoint_dir(policy_type)
    policy = get_policy_class(policy_type).from_pretrained(ckpt)
    preprocessor, postprocessor = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    fixture.use_fake_text_encoder(policy)
    return policy, preprocessor, postprocessor


@pytest.mark.parametrize("policy_type", fixture.POLICY_TYPES)
def test_registered_names_resolve_the_policy_and_its_processors(policy_type):
    cls = get_policy_class(policy_type)
    assert cls.__name__ == POLICY_CLASS_NAMES[policy_type] and cls.name == policy_type
    assert PreTrainedConfig.get_choice_class(policy_type) is cls.config_class
    config = PreTrainedConfig.from_pretrained(fixture.checkpoint_dir(policy_type))
    preprocessor, _ = make_pre_post_processors(config, dataset_stats=fixture.STATS)  # `processor_<type>`
    saved = json.loads((fixture.checkpoint_dir(policy_type) / "policy_preprocessor.json").read_text())
    assert [s["registry_name"] for s in saved["steps"]] == [
        s["registry_name"] for s in preprocessor.get_config()["steps"]
    ]


@pytest.mark.parametrize("policy_type", fixture.POLICY_TYPES)
def test_old_config_json_decodes_to_the_same_fields(policy_type):
    saved = json.loads((fixture.checkpoint_dir(policy_type) / "config.json").read_text())
    config = PreTrainedConfig.from_pretrained(fixture.checkpoint_dir(policy_type))
    assert config.type == policy_type
    encoded = json.loads(json.dumps(draccus.encode(config, PreTrainedConfig)))
    added = ADDED_FIELDS[policy_type]
    # LeRobot 0.7 adds fields of its own (`dtype`, `trust_remote_code`) and records where it loaded from.
    lerobot_added = set(encoded) - set(saved) - added
    assert lerobot_added <= LEROBOT_07_FIELDS, lerobot_added
    assert encoded.pop("pretrained_path") in (None, str(fixture.checkpoint_dir(policy_type)))
    saved.pop("pretrained_path")
    assert {k: v for k, v in encoded.items() if k not in added | lerobot_added} == saved
    defaults = type(config)()
    assert all(getattr(config, f) == getattr(defaults, f) for f in added)


@pytest.mark.parametrize("policy_type", fixture.POLICY_TYPES)
def test_old_checkpoint_loads_every_weight(policy_type):
    policy, _, _ = _load(policy_type)
    saved = load_file(fixture.checkpoint_dir(policy_type) / "model.safetensors")
    state = policy.state_dict()
    assert set(state) == set(saved)
    for key, value in saved.items():
        assert torch.equal(state[key], value), key


@pytest.mark.parametrize("policy_type", fixture.POLICY_TYPES)
def test_old_checkpoint_gives_the_same_outputs(policy_type):
    policy, preprocessor, postprocessor = _load(policy_type)
    io = load_file(fixture.io_file(policy_type))
    inputs = {k.removeprefix("in."): v for k, v in io.items() if k.startswith("in.")}
    outputs = fixture.compute_outputs(policy, preprocessor, postprocessor, inputs)
    assert set(outputs) == {k.removeprefix("out.") for k in io if k.startswith("out.")}
    for name, value in outputs.items():
        expected = io[f"out.{name}"]
        scale = expected.abs().max().item() if expected.is_floating_point() and expected.numel() else 1.0
        torch.testing.assert_close(
            value, expected, rtol=1e-5, atol=1e-5 * max(scale, 1.0), msg=lambda m, n=name: f"{n}: {m}"
        )
