"""Write the tiny TC-FMP and SFP checkpoints that tests/policy/test_checkpoint_compat.py loads.

Each checkpoint is what lerobot-train writes to `pretrained_model/`: `config.json` and
`model.safetensors` (`save_pretrained`) and the processors (`policy_preprocessor.json`,
`policy_postprocessor.json` and their normaliser state files). Beside each checkpoint,
`<type>_io.safetensors` holds fixed inputs and the outputs the policy gave for them when it was
written: an offline action chunk, the per-sample training loss under a fixed seed, and a run of
`select_action` through the saved processors (raw observations in, raw actions out) that re-plans,
so a later version of the code can prove that a checkpoint written before it still loads and acts
the same. The policies are state + environment-state (no camera: a ResNet would weigh 45 MB), at
test widths, with every weight moved off its initial value (and TC-FMP's EMA apart from its model).
The instruction is embedded by the deterministic fake encoder of tests/policy_helpers.py; the real
sentence encoder is never part of a checkpoint.

Everything is looked up through LeRobot's registry (`PreTrainedConfig.get_choice_class`,
`get_policy_class`, `make_pre_post_processors`), so this script does not depend on where the
policy modules live. Run it from the repository root only to deliberately re-create the fixtures
(that breaks the compatibility the test guards; say so in the commit):

    PYTHONPATH=src python tests/make_tiny_checkpoints.py
"""

import shutil
from pathlib import Path

import torch
from safetensors.torch import save_file

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

import lerobot_tcfmp  # noqa: F401  (registers `tcfmp` and `sfp`)
from lerobot_tcfmp.nn.text import CachedTextEncoder

from policy_helpers import CountingEncode

CHECKPOINTS = Path(__file__).resolve().parent / "fixtures" / "checkpoints"

POLICY_TYPES = ("tcfmp", "sfp")
STATE_DIM, ENV_DIM, ACTION_DIM, BATCH = 2, 16, 2, 2
TASKS = ["Push the T to the left goal.", "Push the T to the right goal."]
STATS = {  # PushT-like raw ranges
    "observation.state": {"min": torch.zeros(STATE_DIM), "max": torch.full((STATE_DIM,), 512.0)},
    "observation.environment_state": {"min": torch.zeros(ENV_DIM), "max": torch.full((ENV_DIM,), 512.0)},
    "action": {"min": torch.full((ACTION_DIM,), 10.0), "max": torch.full((ACTION_DIM,), 500.0)},
}
FEATURES = dict(
    input_features={
        "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        "observation.environment_state": PolicyFeature(FeatureType.ENV, (ENV_DIM,)),
    },
    output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
    device="cpu",
    push_to_hub=False,
)
CONFIG_OVERRIDES = {
    "tcfmp": dict(down_dims=(16, 32), n_groups=4, time_embed_dim=16, text_embed_dim=8, use_ema=True),
    "sfp": dict(hidden_dims=(32, 32), time_embed_dim=16),
}


def checkpoint_dir(policy_type: str) -> Path:
    return CHECKPOINTS / policy_type


def io_file(policy_type: str) -> Path:
    return CHECKPOINTS / f"{policy_type}_io.safetensors"


def use_fake_text_encoder(policy) -> None:
    """Swap in the deterministic fake sentence encoder (TC-FMP only; SFP has no text)."""
    if getattr(policy, "text_encoder", None) is not None:
        policy.text_encoder = CachedTextEncoder(
            lambda: CountingEncode(policy.config.text_embed_dim), policy.config.text_embed_dim
        )


def make_inputs(config) -> dict[str, torch.Tensor]:
    """Fixed inputs: an offline batch in normalised units (B, S, ...) with its actions, the noise of
    TC-FMP's chunk, and raw (unnormalised) single-step observations for `select_action`."""
    g = torch.Generator().manual_seed(1234)
    s, t = config.n_obs_steps, config.horizon
    pad = torch.zeros(BATCH, t, dtype=torch.bool)
    pad[1, -3:] = True  # the second sample ends three frames early
    return {
        "observation.state": torch.rand(BATCH, s, STATE_DIM, generator=g) * 2 - 1,
        "observation.environment_state": torch.rand(BATCH, s, ENV_DIM, generator=g) * 2 - 1,
        "action": torch.rand(BATCH, t, ACTION_DIM, generator=g) * 2 - 1,
        "action_is_pad": pad,
        "noise": torch.randn(BATCH, t, ACTION_DIM, generator=g),
        "raw.observation.state": torch.rand(BATCH, STATE_DIM, generator=g) * 512,
        "raw.observation.environment_state": torch.rand(BATCH, ENV_DIM, generator=g) * 512,
    }


def compute_outputs(policy, preprocessor, postprocessor, inputs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The outputs the compatibility test compares: `chunk` (B, H_a, A) from the offline batch,
    `loss` (B,) under seed 0, and `actions` (2 H_a + 1, B, A) from `select_action` through the
    processors under seed 1 (three chunks: re-planning, and SFP's carry from chunk to chunk)."""
    obs_keys = ("observation.state", "observation.environment_state")
    offline = {k: inputs[k] for k in obs_keys}
    train = dict(offline, action=inputs["action"], action_is_pad=inputs["action_is_pad"])
    if policy.name == "tcfmp":
        offline["task"] = train["task"] = list(TASKS)
    policy.eval()
    policy.reset()
    kwargs = {"noise": inputs["noise"]} if policy.name == "tcfmp" else {}
    chunk = policy.predict_action_chunk(offline, **kwargs)
    if policy.name == "tcfmp":  # the H_a actions select_action executes: the fixtures' chunk
        chunk = chunk[:, : policy.config.n_action_steps]
    torch.manual_seed(0)
    with torch.no_grad():
        loss, _ = policy.forward(train, reduction="none")
    policy.reset()
    torch.manual_seed(1)
    raw_step = {k: inputs[f"raw.{k}"] for k in obs_keys}
    if policy.name == "tcfmp":
        raw_step["task"] = list(TASKS)
    actions = []
    for _ in range(2 * policy.config.n_action_steps + 1):
        with torch.no_grad():
            actions.append(postprocessor(policy.select_action(preprocessor(dict(raw_step)))))
    policy.reset()
    return {"chunk": chunk, "loss": loss, "actions": torch.stack(actions)}


def perturb(policy, seed: int) -> None:
    """Move every parameter off its initial value (the null text embedding included)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in policy.model.parameters():
            p.add_(torch.randn(p.shape, generator=g) * 0.05)


def build_policy(policy_type: str):
    torch.manual_seed(0)
    config = PreTrainedConfig.get_choice_class(policy_type)(**FEATURES, **CONFIG_OVERRIDES[policy_type])
    policy = get_policy_class(policy_type)(config, dataset_stats=STATS)
    perturb(policy, seed=1)
    if getattr(policy, "ema", None) is not None:
        policy.update()  # the EMA starts as a copy of the perturbed model ...
        perturb(policy, seed=2)  # ... and the model moves on: inference (EMA) and loss (model) differ
    return policy


def main() -> None:
    for policy_type in POLICY_TYPES:
        out = checkpoint_dir(policy_type)
        if out.exists():
            shutil.rmtree(out)
        policy = build_policy(policy_type)
        policy.save_pretrained(out)
        preprocessor, postprocessor = make_pre_post_processors(policy.config, dataset_stats=STATS)
        preprocessor.save_pretrained(out)
        postprocessor.save_pretrained(out)
        use_fake_text_encoder(policy)
        inputs = make_inputs(policy.config)
        outputs = compute_outputs(policy, preprocessor, postprocessor, inputs)
        tensors = {f"in.{k}": v.contiguous() for k, v in inputs.items()}
        tensors.update({f"out.{k}": v.contiguous() for k, v in outputs.items()})
        save_file(tensors, io_file(policy_type))
        size = sum(f.stat().st_size for f in out.iterdir())
        print(f"{policy_type}: {out} ({size / 1024:.0f} KiB), outputs {', '.join(outputs)}")


if __name__ == "__main__":
    main()
