"""State-only policies (TC-FMP, FMP, SFP): `observation.state` is the only input, as for the insertion
task's 36-D `agent_pos` (18-D actions). Build, loss, select_action, and an exact save/load round trip."""

import pytest
import torch

from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig
from lerobot_tcfmp.sfp.modeling_sfp import SFPPolicy
from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from policy_helpers import TEXT_DIM, with_fake_text

STATE_DIM, ACTION_DIM = 36, 18
TASK = "Insert the dynamic adapter into the stationary adapter."
FEATURES = dict(
    input_features={"observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,))},
    output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
)
# The horizons of configs/insertion_state_cpu.json (H_o 16, H_p 24, H_a 4) at test widths.
HORIZONS = dict(n_obs_steps=16, horizon=24, n_action_steps=4, drop_n_last_frames=5)
METHODS = ("tcfmp", "fmp", "sfp")


def make_policy(method: str):
    torch.manual_seed(0)
    common = dict(FEATURES, **HORIZONS, device="cpu", push_to_hub=False)
    if method == "sfp":
        return SFPPolicy(SFPConfig(hidden_dims=(32, 32), time_embed_dim=16, start_from_state=False, **common))
    text = dict(text_embed_dim=TEXT_DIM) if method == "tcfmp" else dict(use_text=False, cfg_drop_prob=0.0)
    policy = TCFMPPolicy(TCFMPConfig(down_dims=(16, 32), n_groups=4, time_embed_dim=16, **text, **common))
    return with_fake_text(policy)


def perturb(policy) -> None:
    """Move every weight away from its initial value."""
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(torch.randn_like(p) * 0.01)


def training_batch(batch_size: int = 3) -> dict:
    s, t = HORIZONS["n_obs_steps"], HORIZONS["horizon"]
    return {
        "observation.state": torch.rand(batch_size, s, STATE_DIM) * 2 - 1,
        "action": torch.rand(batch_size, t, ACTION_DIM) * 2 - 1,
        "action_is_pad": torch.zeros(batch_size, t, dtype=torch.bool),
        "task": [TASK] * batch_size,
    }


def step_observation(batch_size: int = 2) -> dict:
    return {"observation.state": torch.rand(batch_size, STATE_DIM) * 2 - 1, "task": [TASK] * batch_size}


@pytest.mark.parametrize("method", METHODS)
def test_state_only_builds_without_camera_or_environment_state(method):
    policy = make_policy(method)
    assert not policy.config.image_features and policy.config.env_state_feature is None
    encoder = policy.model.obs_encoder
    assert encoder.rgb_encoder is None and not encoder.use_env_state
    assert encoder.output_dim == STATE_DIM * HORIZONS["n_obs_steps"]  # the state history, nothing else


@pytest.mark.parametrize("method", METHODS)
def test_state_only_loss_is_finite_and_trains_every_weight(method):
    policy = make_policy(method)
    perturb(policy)  # zero-initialised output layers would block the gradient to the inputs
    policy.train()
    batch = training_batch()
    batch["observation.state"].requires_grad_(True)
    loss, info = policy.forward(batch)
    assert loss.ndim == 0 and torch.isfinite(loss) and loss.item() > 0
    loss.backward()
    # The loss depends on every step of the state history: the state is the conditioning.
    state_grad = batch["observation.state"].grad
    assert state_grad is not None and (state_grad.abs().sum(dim=(0, 2)) > 0).all()
    no_grad = [n for n, p in policy.named_parameters() if p.requires_grad and p.grad is None and "null" not in n]
    assert not no_grad, f"parameters without a gradient: {no_grad}"
    losses, _ = policy.forward(training_batch(), reduction="none")
    assert losses.shape == (3,)


@pytest.mark.parametrize("method", METHODS)
def test_state_only_select_action_shapes_and_replanning(method):
    policy = make_policy(method)
    policy.eval()
    obs = step_observation(batch_size=2)
    actions = [policy.select_action(obs) for _ in range(HORIZONS["n_action_steps"] + 1)]
    for a in actions:
        assert a.shape == (2, ACTION_DIM) and torch.isfinite(a).all()
    # One chunk of H_a actions, then a new one: the action queue refills after H_a steps.
    assert len(policy._queues["action"]) == HORIZONS["n_action_steps"] - 1
    assert set(policy._queues) == {"observation.state", "action"}  # no camera or env-state queue
    chunk = policy.predict_action_chunk(
        {"observation.state": torch.rand(2, HORIZONS["n_obs_steps"], STATE_DIM), "task": [TASK] * 2}
    )
    # TC-FMP's chunk: every action from the current step on (H_p - H_o + 1); SFP's: the H_a it streams.
    span = HORIZONS["horizon"] - HORIZONS["n_obs_steps"] + 1 if method != "sfp" else HORIZONS["n_action_steps"]
    assert chunk.shape == (2, span, ACTION_DIM)


@pytest.mark.parametrize("method", METHODS)
def test_state_only_save_load_round_trip_is_exact(method, tmp_path):
    policy = make_policy(method)
    perturb(policy)
    policy.save_pretrained(tmp_path / "ckpt")
    cls = SFPPolicy if method == "sfp" else TCFMPPolicy
    loaded = cls.from_pretrained(tmp_path / "ckpt")
    with_fake_text(loaded)
    assert set(loaded.state_dict()) == set(policy.state_dict())
    for key, value in policy.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value), key
    assert loaded.config.input_features == policy.config.input_features
    policy.eval()
    loaded.eval()
    obs = step_observation(batch_size=2)
    torch.manual_seed(7)
    expected = torch.stack([policy.select_action(obs) for _ in range(HORIZONS["n_action_steps"] + 1)])
    torch.manual_seed(7)
    got = torch.stack([loaded.select_action(obs) for _ in range(HORIZONS["n_action_steps"] + 1)])
    assert torch.equal(got, expected)


@pytest.mark.parametrize("config_cls", [TCFMPConfig, SFPConfig])
def test_missing_state_still_names_the_problem_and_the_fix(config_cls):
    cfg = config_cls(
        input_features={"observation.environment_state": PolicyFeature(FeatureType.ENV, (16,))},
        output_features=FEATURES["output_features"],
        device="cpu",
        push_to_hub=False,
    )
    with pytest.raises(ValueError, match=r"needs `observation.state`.*observation.environment_state.*rename_map"):
        cfg.validate_features()
