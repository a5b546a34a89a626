"""`config_checks`: range checks that name the `--policy.<field>` flag, and the config's own message
reaching the CLI user (draccus would print only "Couldn't instantiate class TCFMPConfig"), through
tcfmp-train and lerobot-eval."""

import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lerobot_tcfmp.config_checks import check_number, check_positive_ints, report_config_errors

from policy_helpers import tiny_policy

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("value", "kwargs", "message"),
    [
        (float("nan"), {}, r"`lr` must be a finite number in \(-inf, inf\), got nan: pass `--policy.lr=<value>`"),
        (0.0, {"low": 0.0, "low_open": True}, r"in \(0.0, inf\), got 0.0"),
        (1.0, {"high": 1.0, "high_open": True}, r"in \(-inf, 1.0\), got 1.0"),
        (2.5, {"low": 1, "integer": True}, r"must be an integer in \[1, inf\)"),
        (4.0, {"low": 1, "integer": True}, r"must be an integer in \[1, inf\), got 4.0"),  # as draccus: no float
        (True, {"integer": True}, r"must be an integer in \(-inf, inf\), got True"),
        (1e9, {"low": 0, "high": 100.0}, r"must be a finite number in \[0, 100.0\], got 1000000000.0"),
        (True, {}, r"got True"),
        ("3", {}, r"got '3'"),
    ],
)
def test_check_number_refuses_with_the_flag_and_the_range(value, kwargs, message):
    with pytest.raises(ValueError, match=message):
        check_number("lr", value, **kwargs)


def test_check_number_accepts_inclusive_bounds_and_numpy_numbers():
    check_number("lr", 0.0, low=0.0)
    check_number("lr", 1.0, high=1.0)
    check_number("steps", 4, low=1, integer=True)
    check_number("steps", np.int64(4), low=1, integer=True)
    check_number("lr", np.float32(0.5), low=0.0)
    with pytest.raises(ValueError, match=r"`down_dims\[1\]` .*--policy.down_dims="):  # the flag without the index
        check_number("down_dims[1]", 0, low=1, integer=True)


def test_check_positive_ints():
    check_positive_ints("down_dims", (16, 32))
    for bad in ((), (16, 0), (16, True), (16.0,)):
        with pytest.raises(ValueError, match="`down_dims` must be one or more positive integers"):
            check_positive_ints("down_dims", bad)


def test_report_config_errors_logs_the_reason_then_reraises(caplog):
    def validate():
        raise ValueError("`horizon` must be ...")

    with caplog.at_level(logging.ERROR, logger="lerobot_tcfmp.config"), pytest.raises(ValueError, match="horizon"):
        report_config_errors(validate, "TCFMPConfig")
    assert caplog.records[-1].getMessage() == "Invalid TCFMPConfig: `horizon` must be ..."
    report_config_errors(lambda: None, "TCFMPConfig")  # a valid config: nothing raised


def _cli(args: list[str]) -> subprocess.CompletedProcess:
    env = dict(
        os.environ, PYTHONPATH=str(REPO / "src"), HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled"
    )
    return subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)


def test_tcfmp_train_shows_the_config_error():
    proc = _cli(
        [
            sys.executable,
            "-m",
            "lerobot_tcfmp.scripts.train",
            "--policy.type=tcfmp",
            "--policy.n_action_steps=100",
            "--dataset.repo_id=local/pusht",
            "--policy.push_to_hub=false",
        ]
    )
    assert proc.returncode != 0
    output = proc.stdout + proc.stderr
    assert "`n_action_steps` must be in [1, horizon - n_obs_steps + 1] = [1, 15], got 100" in output, output[-3000:]


def test_lerobot_eval_override_guidance_nan_is_refused(tmp_path):
    tiny_policy(fake_text=False).save_pretrained(tmp_path / "ckpt")
    proc = _cli(
        [
            str(Path(sys.executable).parent / "lerobot-eval"),
            f"--policy.path={tmp_path / 'ckpt'}",
            "--policy.guidance_scale=nan",
            "--env.type=pusht",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            f"--output_dir={tmp_path / 'eval'}",
        ]
    )
    assert proc.returncode != 0
    output = proc.stdout + proc.stderr
    assert "`guidance_scale` must be a finite number in [0, 100.0], got nan" in output, output[-3000:]
    assert not (tmp_path / "eval").exists()
