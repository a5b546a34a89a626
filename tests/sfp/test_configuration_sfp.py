"""SFPConfig: every numeric field's range, each error naming the field, and the valid edge values."""

import pytest

from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig

NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    "field,value",
    [
        ("sigma0", NAN),
        ("sigma0", -0.1),
        ("stabilization_gain", INF),
        ("optimizer_lr", NAN),
        ("spatial_softmax_num_keypoints", 0),
        ("drop_n_last_frames", -1),
        ("scheduler_warmup_steps", -1),
        ("integration_steps_per_action", 1.5),
        ("integration_steps_per_action", 0),
        ("time_embed_dim", 64.0),
        ("hidden_dims", (32.0, 32)),
        ("n_action_steps", 2.5),
        ("n_obs_steps", True),
    ],
)
def test_sfp_config_ranges_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SFPConfig(**{field: value})


def test_valid_edge_values_are_accepted_sfp():
    SFPConfig(sigma0=0.0, stabilization_gain=0.0)
