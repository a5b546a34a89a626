"""The episode clock (`episode_clock_fps`): the conditioning holds the time since the episode's reset, the
training frame's `timestamp` offline and the counted `select_action` steps / fps in a rollout."""

import pytest
import torch

from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

STATE_DIM, ACTION_DIM, FPS = 36, 18, 50.0
HORIZONS = dict(n_obs_steps=2, horizon=8, n_action_steps=2, drop_n_last_frames=5)


def make_policy(**overrides) -> TCFMPPolicy:
    """FMP (no text) with the clock, sampling from the mean (deterministic)."""
    torch.manual_seed(0)
    fields = dict(
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
        down_dims=(16, 32),
        n_groups=4,
        time_embed_dim=16,
        use_text=False,
        cfg_drop_prob=0.0,
        noise_temperature=0.0,
        episode_clock_fps=FPS,
        episode_clock_embed_dim=8,
        device="cpu",
        push_to_hub=False,
        **HORIZONS,
    )
    cfg = TCFMPConfig(**{**fields, **overrides})
    policy = TCFMPPolicy(cfg)
    with torch.no_grad():  # move every weight off its (partly zero) initial value
        for p in policy.parameters():
            p.add_(torch.randn_like(p) * 0.05)
    return policy.eval()


def training_batch(timestamps: list[float]) -> dict:
    b, s, t = len(timestamps), HORIZONS["n_obs_steps"], HORIZONS["horizon"]
    g = torch.Generator().manual_seed(1)
    return {
        "observation.state": torch.rand(b, s, STATE_DIM, generator=g) * 2 - 1,
        "action": torch.rand(b, t, ACTION_DIM, generator=g) * 2 - 1,
        "action_is_pad": torch.zeros(b, t, dtype=torch.bool),
        "timestamp": torch.tensor(timestamps),
    }


def test_the_clock_is_trained_from_the_batch_timestamp_and_required():
    policy = make_policy().train()
    batch = training_batch([0.0, 1.5, 3.0])
    loss, _ = policy.forward(batch)
    loss.backward()
    clock_grads = [p.grad for p in policy.model.clock_embedding.parameters()]
    assert all(g is not None and g.abs().sum() > 0 for g in clock_grads)
    del batch["timestamp"]
    with pytest.raises(ValueError, match=r"batch\['timestamp'\].*episode_clock_fps=null"):
        policy.forward(batch)


def test_a_rollout_plans_each_chunk_at_the_counted_step_time():
    policy = make_policy()
    obs = {"observation.state": torch.rand(2, STATE_DIM) * 2 - 1}
    stacked = {"observation.state": obs["observation.state"].unsqueeze(1).repeat(1, HORIZONS["n_obs_steps"], 1)}
    n_a = HORIZONS["n_action_steps"]
    policy.reset()
    online = torch.stack([policy.select_action(obs) for _ in range(3 * n_a)], dim=1)  # chunks at steps 0, 2, 4
    assert policy._episode_step == 3 * n_a
    # With the queues filled, predict_action_chunk plans at the newest queued observation's time (frame 5)
    queued = policy.predict_action_chunk({})
    policy.reset()  # offline (empty queues): at the batch's timestamps
    newest = policy.predict_action_chunk({**stacked, "timestamp": torch.full((2,), (3 * n_a - 1) / FPS)})
    assert torch.allclose(queued, newest, atol=1e-6)
    for k in range(1, 3):  # from step H_a on, every queued observation is `obs`, as in `stacked`
        step = k * n_a
        offline = policy.predict_action_chunk({**stacked, "timestamp": torch.full((2,), step / FPS)})
        assert torch.allclose(online[:, step : step + n_a], offline[:, :n_a], atol=1e-6)
    at_zero = policy.predict_action_chunk({**stacked, "timestamp": torch.zeros(2)})
    assert not torch.allclose(online[:, 2 * n_a : 3 * n_a], at_zero[:, :n_a], atol=1e-4)  # the clock moves the plan
    policy.reset()
    assert policy._episode_step == 0


def test_an_offline_batch_without_timestamp_names_the_fix():
    policy = make_policy()
    stacked = {"observation.state": torch.rand(2, HORIZONS["n_obs_steps"], STATE_DIM)}
    with pytest.raises(ValueError, match=r"batch\['timestamp'\].*select_action"):
        policy.predict_action_chunk(stacked)


def test_a_failed_step_does_not_advance_the_clock():
    policy = make_policy()
    policy.reset()
    policy.select_action({"observation.state": torch.zeros(2, STATE_DIM)}, noise=torch.zeros(2, 8, ACTION_DIM))
    with pytest.raises(ValueError, match="noise"):  # fails while planning the second chunk, inside the roll-back
        for _ in range(HORIZONS["n_action_steps"]):
            policy.select_action({"observation.state": torch.zeros(2, STATE_DIM)}, noise=torch.zeros(2, 3, ACTION_DIM))
    assert policy._episode_step == HORIZONS["n_action_steps"]


def test_save_load_keeps_the_clock_exactly(tmp_path):
    policy = make_policy()
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = TCFMPPolicy.from_pretrained(tmp_path / "ckpt").eval()
    assert loaded.config.episode_clock_fps == FPS and loaded.config.episode_clock_embed_dim == 8
    batch = {"observation.state": torch.rand(2, HORIZONS["n_obs_steps"], STATE_DIM), "timestamp": torch.ones(2)}
    assert torch.equal(loaded.predict_action_chunk(batch), policy.predict_action_chunk(batch))


@pytest.mark.parametrize(("field", "value"), [("episode_clock_fps", 0.0), ("episode_clock_embed_dim", 5)])
def test_bad_clock_settings_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        make_policy(**{field: value})
