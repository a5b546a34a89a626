"""`sampler_sweep`'s plan and keys: time grids parsed into the policy fields they set, older keys unchanged (so a
resumed sweep skips what it already holds), malformed grids refused on the command line."""

import pytest
from sampler_sweep import entry_key, main, plan

from lerobot_tcfmp.flow.time_grids import time_grid_fields


def test_keys_without_the_new_settings_are_the_old_ones():
    assert entry_key("euler", 10, 5.0) == "euler-10-w5"
    assert entry_key("euler", 10, 5.0, None, 0.0) == "euler-10-w5-t0"
    assert entry_key("euler", 2, 5.0, None, None, "jump:0.8") == "euler-2-w5-grid_jump:0.8"


def test_the_plan_crosses_grids_with_the_samplers():
    todo = plan(["euler"], [1, 2], [5.0], [None], ["uniform", "jump:0.7"])
    assert todo == [
        ("euler", 1, 5.0, None, "uniform"),
        ("euler", 2, 5.0, None, "uniform"),
        ("euler", 1, 5.0, None, "jump:0.7"),
        ("euler", 2, 5.0, None, "jump:0.7"),
    ]


def test_grid_specs_set_the_policy_fields():
    assert time_grid_fields("uniform") == {"time_grid": "uniform"}
    assert time_grid_fields("front_loaded:3") == {"time_grid": "front_loaded", "time_grid_power": 3.0}
    assert time_grid_fields("jump:0.75") == {"time_grid": "jump", "time_grid_jump": 0.75}
    for bad in ("jump", "uniform:2", "cosine:1", "jump:1.5"):
        with pytest.raises(ValueError):
            time_grid_fields(bad)


def test_a_malformed_grid_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(
            [
                "--checkpoint",
                str(tmp_path),
                "--train-seed",
                "0",
                "--out",
                str(tmp_path / "o.json"),
                "--time-grids",
                "jump",
            ]
        )
    assert e.value.code == 2 and "front_loaded:<power>" in capsys.readouterr().err
