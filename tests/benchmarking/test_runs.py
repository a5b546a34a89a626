"""`benchmarking.runs`: the policy flags parse into the configs LeRobot builds (draccus, no training), and a
benchmark run stopped during its evaluation continues with `--resume` (`runs.train_and_evaluate`).

The training command is a stand-in script that writes K checkpoints with a tiny model.safetensors; the
evaluation is a stand-in function, so every case runs in a second.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import draccus
import pytest

from lerobot.configs.types import NormalizationMode
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

from lerobot_tcfmp.benchmarking import runs
from lerobot_tcfmp.benchmarking.runs import policy_flags

FAKE_TRAIN = """
import json, sys
from pathlib import Path
import numpy as np
from safetensors.numpy import save_file
out = Path(next(a for a in sys.argv if a.startswith("--output_dir=")).split("=", 1)[1])
steps = int(next(a for a in sys.argv if a.startswith("--steps=")).split("=", 1)[1])
every = int(next(a for a in sys.argv if a.startswith("--save_freq=")).split("=", 1)[1])
for step in range(every, steps + 1, every):
    d = out / "checkpoints" / f"{step:06d}" / "pretrained_model"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"type": "fake"}))
    (d / "train_config.json").write_text(json.dumps({"optimizer": {"lr": 0.1}, "scheduler": None}))
    save_file({"w": np.zeros((2, 3), dtype=np.float32)}, str(d / "model.safetensors"))
"""


@pytest.fixture
def fake_train(tmp_path, monkeypatch) -> SimpleNamespace:
    """tcfmp-train replaced by FAKE_TRAIN: its command `prefix` and the trainings run (`calls`)."""
    script = tmp_path / "fake_train.py"
    script.write_text(FAKE_TRAIN)
    prefix = [sys.executable, str(script)]
    monkeypatch.setattr(runs, "tcfmp_train_command", lambda: prefix)
    calls = []
    real_run = subprocess.run

    def counting_run(cmd, *a, **kw):
        if list(cmd[: len(prefix)]) == prefix:  # not e.g. platform's `uname -p`
            calls.append(cmd)
        return real_run(cmd, *a, **kw)

    monkeypatch.setattr(runs.subprocess, "run", counting_run)
    monkeypatch.setattr(runs, "git_info", lambda: {"commit": "abc", "dirty": False})
    return SimpleNamespace(prefix=prefix, calls=calls)


def _run(tmp_path: Path, fake: SimpleNamespace, name: str, evaluate, *, resume: bool, steps=6, episodes=3, flags=()):
    train_dir = tmp_path / "work" / name
    cmd = [*fake.prefix, f"--output_dir={train_dir}", "--job_name=fmp_seed0", f"--steps={steps}", "--save_freq=2"]
    cmd += list(flags)
    result = {"benchmark": "fake", "method": "fmp", "seed": 0, "steps": steps, "eval": {"episodes": episodes}}
    result |= {"command": ["python", "runner.py", *(["--resume"] if resume else [])], "created_utc": name[-16:]}
    path = tmp_path / "results" / f"{name}.json"
    return runs.train_and_evaluate(cmd, train_dir, steps // 2, result, path, evaluate, resume=resume)


def _evaluator(seen: list, fail_at: int | None = None):
    def evaluate(model_dir: Path) -> dict:
        step = int(model_dir.parent.name)
        if step == fail_at:
            raise RuntimeError("session ended")
        seen.append(step)
        return {"pc_success": float(step), "eval_s": 1.0}

    return evaluate


def test_a_run_stopped_during_evaluation_resumes_without_training(tmp_path, fake_train):
    seen = []
    with pytest.raises(RuntimeError, match="session ended"):
        _run(tmp_path, fake_train, "seed0_h_20260101T000000Z", _evaluator(seen, fail_at=4), resume=False)
    partial = tmp_path / "results" / "seed0_h_20260101T000000Z.partial.json"
    assert seen == [2] and json.loads(partial.read_text())["complete"] is False
    assert len(fake_train.calls) == 1

    seen.clear()
    path = _run(tmp_path, fake_train, "seed0_h_20260102T000000Z", _evaluator(seen), resume=True)
    assert len(fake_train.calls) == 1, "resuming must not train again"
    assert seen == [4, 6], "only the checkpoints the partial file lacks are evaluated"
    assert path == tmp_path / "results" / "seed0_h_20260101T000000Z.json"  # the stopped run's own file
    assert not partial.exists() and not (tmp_path / "work" / "seed0_h_20260102T000000Z").exists()
    r = json.loads(path.read_text())
    assert r["complete"] is True and [c["step"] for c in r["checkpoints"]] == [2, 4, 6]
    assert [c["pc_success"] for c in r["checkpoints"]] == [2.0, 4.0, 6.0]
    assert r["eval_wall_s"] == 3.0 and r["train_wall_s"] > 0
    assert r["created_utc"] == "20260101T000000Z" and "--resume" not in r["command"]
    [resumed] = r["resumed"]
    assert resumed["checkpoints_done"] == [2] and resumed["git"] == {"commit": "abc", "dirty": False}
    assert resumed["machine"]["device"] == "cpu"


def test_a_partial_file_of_another_budget_is_not_resumed(tmp_path, fake_train):
    with pytest.raises(RuntimeError):
        _run(tmp_path, fake_train, "seed0_h_20260101T000000Z", _evaluator([], fail_at=2), resume=False)
    seen = []
    path = _run(tmp_path, fake_train, "seed0_h_20260102T000000Z", _evaluator(seen), resume=True, episodes=5)
    assert len(fake_train.calls) == 2 and seen == [2, 4, 6]  # trained and evaluated afresh
    assert path.name == "seed0_h_20260102T000000Z.json"
    assert (tmp_path / "results" / "seed0_h_20260101T000000Z.partial.json").exists()  # the other run is kept


def test_a_different_training_command_is_not_resumed(tmp_path, fake_train):
    with pytest.raises(RuntimeError):
        _run(tmp_path, fake_train, "seed0_h_20260101T000000Z", _evaluator([], fail_at=2), resume=False)
    # the same result fields, another training flag (e.g. a learning rate)
    lr = ["--policy.optimizer_lr=0.5"]
    path = _run(tmp_path, fake_train, "seed0_h_20260102T000000Z", _evaluator([]), resume=True, flags=lr)
    assert len(fake_train.calls) == 2 and path.name == "seed0_h_20260102T000000Z.json"


def test_resume_without_a_partial_file_trains_afresh(tmp_path, fake_train):
    path = _run(tmp_path, fake_train, "seed0_h_20260101T000000Z", _evaluator([]), resume=True)
    assert len(fake_train.calls) == 1 and json.loads(path.read_text())["complete"] is True
    assert not list((tmp_path / "results").glob("*.partial.json"))


@pytest.mark.parametrize(("deleted", "n_left"), [("checkpoints/000006", 2), ("", 0)])  # one checkpoint, the run
def test_a_partial_file_whose_checkpoints_are_gone_is_not_resumed(tmp_path, fake_train, caplog, deleted, n_left):
    with pytest.raises(RuntimeError):
        _run(tmp_path, fake_train, "seed0_h_20260101T000000Z", _evaluator([], fail_at=4), resume=False)
    shutil.rmtree(tmp_path / "work" / "seed0_h_20260101T000000Z" / deleted)
    seen = []
    path = _run(tmp_path, fake_train, "seed0_h_20260102T000000Z", _evaluator(seen), resume=True)
    assert len(fake_train.calls) == 2 and seen == [2, 4, 6] and path.name == "seed0_h_20260102T000000Z.json"
    assert f"{n_left} of its 3 checkpoints" in caplog.text and "delete that partial file" in caplog.text
    assert (tmp_path / "results" / "seed0_h_20260101T000000Z.partial.json").exists()


HORIZONS = {"n_obs_steps": 16, "horizon": 24, "n_action_steps": 4}


def _diffusion_config() -> DiffusionConfig:
    flags = policy_flags("diffusion", None, [32, 64], HORIZONS, 10, [64], crop_shape=None, instruction=None)
    policy = [f for f in flags if f.startswith("--policy.") and not f.startswith("--policy.type=")]
    args = [f.replace("--policy.", "--", 1) for f in policy]
    return draccus.parse(DiffusionConfig, args=args)


def test_diffusion_normalises_environment_state():
    # LeRobot's default mapping has no ENV entry, so its normaliser would pass environment_state raw.
    assert "ENV" not in DiffusionConfig().normalization_mapping
    cfg = _diffusion_config()
    assert cfg.normalization_mapping["ENV"] is NormalizationMode.MIN_MAX
    assert cfg.normalization_mapping["STATE"] is NormalizationMode.MIN_MAX
    assert cfg.normalization_mapping["ACTION"] is NormalizationMode.MIN_MAX
    assert cfg.normalization_mapping["VISUAL"] is NormalizationMode.MEAN_STD
    assert (cfg.n_obs_steps, cfg.horizon, cfg.n_action_steps) == (16, 24, 4)
    assert cfg.noise_scheduler_type == "DDIM" and cfg.num_inference_steps == 10
