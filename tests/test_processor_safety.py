"""`processor_safety`: a processor file of a checkpoint never runs code, and a truncated normaliser file
is named before LeRobot reads it."""

import json
from pathlib import Path

import pytest
import torch

from lerobot.policies.factory import make_pre_post_processors

from lerobot_tcfmp.processor_safety import ProcessorFileError, check_processor_files
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from policy_helpers import tiny_policy

STATS = {
    "observation.state": {"min": torch.zeros(2), "max": torch.full((2,), 512.0)},
    "observation.environment_state": {"min": torch.zeros(16), "max": torch.full((16,), 512.0)},
    "action": {"min": torch.zeros(2), "max": torch.full((2,), 512.0)},
}


def test_truncated_normaliser_file_names_the_file(tmp_path):
    policy = tiny_policy(fake_text=False)
    ckpt = tmp_path / "ckpt"
    policy.save_pretrained(ckpt)
    pre, post = make_pre_post_processors(policy.config, dataset_stats=STATS)
    pre.save_pretrained(ckpt)
    post.save_pretrained(ckpt)
    assert len(check_processor_files(ckpt)) == 2  # LeRobot's own steps pass
    state = next(ckpt.glob("policy_preprocessor_step_*_normalizer_processor.safetensors"))
    state.write_bytes(state.read_bytes()[:-20])
    with pytest.raises(ProcessorFileError, match=state.name):
        TCFMPPolicy.from_pretrained(ckpt)


def _checkpoint_with_processors(tmp_path: Path) -> Path:
    policy = tiny_policy(fake_text=False)
    ckpt = tmp_path / "ckpt"
    policy.save_pretrained(ckpt)
    for pipeline in make_pre_post_processors(policy.config, dataset_stats=STATS):
        pipeline.save_pretrained(ckpt)
    return ckpt


def test_processor_step_naming_arbitrary_code_is_refused_before_it_runs(tmp_path):
    ckpt = _checkpoint_with_processors(tmp_path)
    marker = tmp_path / "pwned"
    path = ckpt / "policy_preprocessor.json"
    config = json.loads(path.read_text())
    config["steps"].insert(0, {"class": "subprocess.Popen", "config": {"args": ["touch", str(marker)]}})
    path.write_text(json.dumps(config))
    with pytest.raises(ProcessorFileError, match=r"step 0 names class 'subprocess.Popen'"):
        check_processor_files(ckpt)
    with pytest.raises(ProcessorFileError, match="subprocess.Popen"):
        TCFMPPolicy.from_pretrained(ckpt)  # lerobot-eval loads the policy before its processors
    assert not marker.exists()

    config["steps"][0] = {"registry_name": "definitely_not_registered", "config": {}}
    path.write_text(json.dumps(config))
    with pytest.raises(ProcessorFileError, match="definitely_not_registered"):
        check_processor_files(ckpt)


def test_registered_steps_by_class_path_are_accepted(tmp_path):
    ckpt = _checkpoint_with_processors(tmp_path)
    path = ckpt / "policy_postprocessor.json"
    config = json.loads(path.read_text())
    from lerobot.processor import DeviceProcessorStep

    config["steps"].append(
        {"class": f"{DeviceProcessorStep.__module__}.DeviceProcessorStep", "config": {"device": "cpu"}}
    )
    path.write_text(json.dumps(config))
    assert len(check_processor_files(ckpt)) == 2
