"""`lerobot_tcfmp.benchmarking.insertion`: the helpers the insertion diagnostics share."""

import json

import pytest

from lerobot_tcfmp.benchmarking.insertion import checkpoint_obs_type, load_comparison_run


def _checkpoint(tmp_path, name: str, features: dict):
    path = tmp_path / name
    path.mkdir()
    (path / "config.json").write_text(json.dumps({"type": "x", "input_features": features}))
    return path


def test_a_checkpoint_that_takes_environment_state_gets_the_env_that_emits_it(tmp_path):
    state = {"observation.state": {"type": "STATE", "shape": [36]}}
    both = {**state, "observation.environment_state": {"type": "ENV", "shape": [36]}}
    assert checkpoint_obs_type(_checkpoint(tmp_path, "flow", state)) == "state"
    assert checkpoint_obs_type(_checkpoint(tmp_path, "dp", both)) == "environment_state_agent_pos"


def test_load_comparison_run_finds_the_training_data_and_refuses_what_it_cannot_use(tmp_path):
    data = tmp_path / "demos"
    (data / "meta").mkdir(parents=True)
    (data / "meta" / "info.json").write_text("{}")
    run = {"benchmark": "insertion_comparison", "complete": True, "data": {"dataset_root": str(data)}}
    path = tmp_path / "run.json"
    path.write_text(json.dumps(run))
    assert load_comparison_run(path)[1] == data
    dagger = {**run, "data": {"dataset_root": "/gone", "train_data": {"root": str(data), "episodes": 3}}}
    path.write_text(json.dumps(dagger))
    assert load_comparison_run(path)[1] == data  # a DAgger run trains on its train_data
    path.write_text(json.dumps({**run, "complete": False}))
    with pytest.raises(SystemExit, match="not a complete insertion_comparison.py result"):
        load_comparison_run(path)
    path.write_text(json.dumps({**run, "data": {"dataset_root": str(tmp_path / "gone")}}))
    with pytest.raises(SystemExit, match="is gone"):
        load_comparison_run(path)
