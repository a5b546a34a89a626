"""Bad input and faults at the policy: NaN observations, dtypes, half-failed steps, config ranges,
config errors through the CLIs, checkpoint mismatches and corrupt files, processor files that name code."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import make_pre_post_processors

from lerobot_tcfmp.checkpoint import CheckpointMismatchError
from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy
from lerobot_tcfmp.processor_safety import ProcessorFileError, check_processor_files
from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig
from lerobot_tcfmp.sfp.modeling_sfp import SFPPolicy

from .helpers import step_observation, tiny_config, tiny_policy

REPO = Path(__file__).resolve().parents[2]
STATS = {
    "observation.state": {"min": torch.zeros(2), "max": torch.full((2,), 512.0)},
    "observation.environment_state": {"min": torch.zeros(16), "max": torch.full((16,), 512.0)},
    "action": {"min": torch.zeros(2), "max": torch.full((2,), 512.0)},
}


def _sfp(**overrides) -> SFPPolicy:
    inputs = {"observation.state": PolicyFeature(FeatureType.STATE, (2,)),
              "observation.environment_state": PolicyFeature(FeatureType.ENV, (16,))}
    kwargs = dict(input_features=inputs, output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
                  hidden_dims=(16, 16), time_embed_dim=16, crop_shape=None, device="cpu", push_to_hub=False)
    torch.manual_seed(0)
    return SFPPolicy(SFPConfig(**{**kwargs, **overrides}))


def _queue_lengths(policy) -> dict[str, int]:
    return {k: len(q) for k, q in policy._queues.items()}


POLICIES = {"tcfmp": lambda: tiny_policy(), "sfp": _sfp}


# ---- 3. NaN/inf observations never become actions -------------------------------------------------
@pytest.mark.parametrize("kind", POLICIES)
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_observation_is_refused_and_nothing_is_queued(kind, bad):
    policy = POLICIES[kind]()
    policy.eval()
    good = step_observation(tiny_config(), batch_size=2)
    policy.select_action(good)  # mid-episode: the queues and SFP's carried action are in use
    before = _queue_lengths(policy)
    carry = getattr(policy, "_carry", None)
    obs = dict(good, **{"observation.environment_state": good["observation.environment_state"].clone()})
    obs["observation.environment_state"][1, 3] = bad
    with pytest.raises(ValueError, match=r"observation.environment_state.*NaN or inf.*rows \[1\]"):
        policy.select_action(obs)
    assert _queue_lengths(policy) == before
    if kind == "sfp":
        assert policy._carry is carry
    for _ in range(2 * policy.config.n_action_steps):  # the episode goes on, never with a NaN action
        assert torch.isfinite(policy.select_action(good)).all()


@pytest.mark.parametrize("kind", POLICIES)
def test_non_finite_generated_actions_raise_and_queue_nothing(kind):
    policy = POLICIES[kind]()
    policy.eval()
    with torch.no_grad():
        next(policy.model.velocity_net.parameters()).fill_(float("nan"))  # diverged weights
    with pytest.raises(FloatingPointError, match="non-finite actions"):
        policy.select_action(step_observation(tiny_config()))
    assert _queue_lengths(policy) == {k: 0 for k in policy._queues}


# ---- 3. every numeric config field is range-checked --------------------------------------------------
NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    "field,value",
    [("guidance_scale", NAN), ("guidance_scale", INF), ("guidance_scale", -1.0), ("optimizer_lr", 0.0),
     ("optimizer_lr", NAN), ("optimizer_lr", -1e-3), ("n_groups", 0), ("kernel_size", -1), ("down_dims", (0, 16)),
     ("down_dims", ()), ("spatial_softmax_num_keypoints", 0), ("drop_n_last_frames", -1),
     ("scheduler_warmup_steps", -5), ("optimizer_eps", 0.0), ("optimizer_weight_decay", NAN),
     ("optimizer_grad_clip_norm", INF), ("horizon", 0), ("text_embed_dim", 0)],
)
def test_tcfmp_config_ranges_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        TCFMPConfig(**{field: value})


@pytest.mark.parametrize(
    "field,value",
    [("sigma0", NAN), ("sigma0", -0.1), ("stabilization_gain", INF), ("optimizer_lr", NAN),
     ("spatial_softmax_num_keypoints", 0), ("drop_n_last_frames", -1), ("scheduler_warmup_steps", -1)],
)
def test_sfp_config_ranges_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SFPConfig(**{field: value})


def test_valid_edge_values_are_accepted():
    TCFMPConfig(guidance_scale=0.0)  # w = 0: unconditional sampling
    TCFMPConfig(drop_n_last_frames=0, scheduler_warmup_steps=0, optimizer_weight_decay=0.0)
    SFPConfig(sigma0=0.0, stabilization_gain=0.0)


# ---- 4. a failed call changes nothing; dtypes are converted as LeRobot's pipeline would ---------------
def test_failed_call_leaves_the_queues_and_the_next_valid_call_works():
    policy = tiny_policy()
    policy.eval()
    good = step_observation(policy.config, batch_size=1)
    policy.select_action(good)
    before = _queue_lengths(policy)
    mixed = dict(good, **{"observation.environment_state": torch.rand(2, 16)})  # env batch 2, state batch 1
    with pytest.raises(ValueError, match="batch size 2 but `observation.state` has 1"):
        policy.select_action(mixed)
    assert _queue_lengths(policy) == before
    assert policy.select_action(good).shape == (1, 2)


@pytest.mark.parametrize("kind", POLICIES)
def test_error_during_generation_restores_the_queues(kind, monkeypatch):
    policy = POLICIES[kind]()
    policy.eval()
    target = policy.model if kind == "sfp" else policy.inference_model

    def broken(*args, **kwargs):
        raise RuntimeError("out of memory")

    monkeypatch.setattr(target, "stream" if kind == "sfp" else "generate_actions", broken)
    with pytest.raises(RuntimeError, match="out of memory"):
        policy.select_action(step_observation(tiny_config()))
    assert _queue_lengths(policy) == {k: 0 for k in policy._queues}


def _actions(policy, obs, seed=0):
    policy.reset()
    torch.manual_seed(seed)
    return policy.select_action(obs)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float16, torch.int64])
def test_state_dtypes_are_converted_like_lerobot(dtype):
    policy = tiny_policy()
    policy.eval()
    obs = step_observation(policy.config)
    obs["observation.state"] = torch.tensor([[3.0, 7.0]])
    obs["observation.environment_state"] = torch.arange(16.0).unsqueeze(0)
    expected = _actions(policy, obs)
    converted = {**obs, **{k: obs[k].to(dtype) for k in ("observation.state", "observation.environment_state")}}
    assert torch.equal(_actions(policy, converted), expected)


def test_uint8_images_are_converted_channel_first_or_last():
    policy = tiny_policy(image=True, env_state=False)
    policy.eval()
    obs = step_observation(policy.config)
    pixels = torch.randint(0, 256, (1, 3, 32, 32), dtype=torch.uint8)
    expected = _actions(policy, {**obs, "observation.image": pixels.float() / 255})
    assert torch.equal(_actions(policy, {**obs, "observation.image": pixels}), expected)
    hwc = pixels.permute(0, 2, 3, 1).contiguous()  # (B, H, W, C) as the env renders it
    assert torch.equal(_actions(policy, {**obs, "observation.image": hwc}), expected)


def test_unconvertible_dtypes_name_key_dtype_and_expected():
    policy = tiny_policy(image=True, env_state=False)
    policy.eval()
    obs = step_observation(policy.config)
    with pytest.raises(ValueError, match=r"`observation.image` has dtype torch.int32.*uint8"):
        policy.select_action({**obs, "observation.image": torch.zeros(1, 3, 32, 32, dtype=torch.int32)})
    with pytest.raises(ValueError, match=r"`observation.state` has dtype torch.bool"):
        policy.select_action({**obs, "observation.state": torch.zeros(1, 2, dtype=torch.bool)})
    assert _queue_lengths(policy) == {k: 0 for k in policy._queues}


# ---- 5. the config's own message reaches the CLI user ---------------------------------------------
def _cli(args: list[str]) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"), HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1",
               WANDB_MODE="disabled")
    return subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)


def test_tcfmp_train_shows_the_config_error():
    proc = _cli([sys.executable, "-m", "lerobot_tcfmp.scripts.train", "--policy.type=tcfmp",
                 "--policy.n_action_steps=100", "--dataset.repo_id=local/pusht", "--policy.push_to_hub=false"])
    assert proc.returncode != 0
    output = proc.stdout + proc.stderr
    assert "`n_action_steps` must be in [1, horizon - n_obs_steps + 1] = [1, 15], got 100" in output, output[-3000:]


def test_lerobot_eval_override_guidance_nan_is_refused(tmp_path):
    tiny_policy(fake_text=False).save_pretrained(tmp_path / "ckpt")
    proc = _cli([str(Path(sys.executable).parent / "lerobot-eval"), f"--policy.path={tmp_path / 'ckpt'}",
                 "--policy.guidance_scale=nan", "--env.type=pusht", "--eval.n_episodes=1", "--eval.batch_size=1",
                 f"--output_dir={tmp_path / 'eval'}"])
    assert proc.returncode != 0
    output = proc.stdout + proc.stderr
    assert "`guidance_scale` must be a finite number in [0, inf), got nan" in output, output[-3000:]
    assert not (tmp_path / "eval").exists()


# ---- 6. checkpoints: mismatches, garbage files, the wrong policy type -------------------------------
def _save(tmp_path: Path, name: str = "ckpt", **overrides) -> Path:
    policy = tiny_policy(fake_text=False, **overrides)
    policy.save_pretrained(tmp_path / name)
    return tmp_path / name


def test_config_weights_mismatch_names_field_and_tensor(tmp_path):
    ckpt = _save(tmp_path, down_dims=(16, 32))
    with pytest.raises(CheckpointMismatchError) as err:
        TCFMPPolicy.from_pretrained(ckpt, config=tiny_config(down_dims=(16, 64)))
    message = str(err.value)
    assert "down_dims=[16, 64] here, [16, 32] saved" in message
    assert "velocity_net" in message and "in the file but" in message
    assert "corrupt" not in message

    with pytest.raises(CheckpointMismatchError, match=r"use_text=False here, True saved"):
        TCFMPPolicy.from_pretrained(ckpt, config=tiny_config(use_text=False, cfg_drop_prob=0.0))


def test_overrides_that_keep_the_shapes_still_load(tmp_path):
    ckpt = _save(tmp_path)
    policy = TCFMPPolicy.from_pretrained(ckpt, config=tiny_config(horizon=32, num_inference_steps=5))
    assert policy.config.horizon == 32  # the U-Net is convolutional in time: no tensor depends on it


def test_garbage_config_json_names_the_file(tmp_path):
    ckpt = _save(tmp_path)
    (ckpt / "config.json").write_text('{"type": "tcfmp", "down_dims": ')
    with pytest.raises(ValueError, match=r"config.json is not valid JSON"):
        TCFMPPolicy.from_pretrained(ckpt)
    (ckpt / "config.json").write_text(json.dumps({"type": "tcfmp", "kernel_size": "wide"}))
    with pytest.raises(ValueError, match=r"config.json is not a valid policy config"):
        TCFMPPolicy.from_pretrained(ckpt)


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


def test_loading_a_checkpoint_as_the_other_policy_names_its_type(tmp_path):
    tcfmp = _save(tmp_path, "tcfmp")
    with pytest.raises(TypeError, match=r"is a `tcfmp` checkpoint \(TCFMPConfig\), not `sfp`"):
        SFPPolicy.from_pretrained(tcfmp)
    _sfp().save_pretrained(tmp_path / "sfp")
    with pytest.raises(TypeError, match=r"is a `sfp` checkpoint \(SFPConfig\), not `tcfmp`"):
        TCFMPPolicy.from_pretrained(tmp_path / "sfp")


# ---- 7. a processor file never runs code ---------------------------------------------------------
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

    config["steps"].append({"class": f"{DeviceProcessorStep.__module__}.DeviceProcessorStep",
                            "config": {"device": "cpu"}})
    path.write_text(json.dumps(config))
    assert len(check_processor_files(ckpt)) == 2
