"""tcfmp-train with the dataset's paraphrase table: the checkpoint knows the task and its phrasings, stores
their sentence embeddings, and the loaded policy warns about an instruction far from all of them."""

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import torch
from safetensors.torch import load_file

from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

REPO = Path(__file__).resolve().parents[2]
TASK = "Push the T-shaped gray block to goal zone in green."
PHRASINGS = ["Move the gray T block onto the green goal zone.", "Take the T-shaped block to the green target."]


def test_paraphrase_training_end_to_end(tmp_path, caplog):
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"paraphrases": {TASK: PHRASINGS}}))
    data, out = tmp_path / "data", tmp_path / "train"
    flags = ["--episodes", "2", "--no-images", "--environment-state", "--instruction", TASK, "--no-progress"]
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled")
    convert = [sys.executable, "-m", "lerobot_tcfmp.scripts.convert_pusht", "--root", str(data), *flags]
    subprocess.run([*convert, "--paraphrases", str(table)], cwd=REPO, env=env, check=True, capture_output=True)
    cmd = [
        sys.executable,
        "-m",
        "lerobot_tcfmp.scripts.train",
        "--config_path=configs/pusht_state_cpu.json",
        "--dataset.repo_id=local/pusht",
        f"--dataset.root={data}",
        f"--output_dir={out}",
        "--steps=2",
        "--save_freq=2",
        "--batch_size=4",
        "--policy.instruction=null",
        "--policy.instruction_paraphrases=dataset",
        "--policy.down_dims=[32,64]",
        "--policy.time_embed_dim=32",
        "--policy.num_inference_steps=2",
    ]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Paraphrase table" in proc.stderr and "2 phrasings of 1 tasks" in proc.stderr

    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((ckpt / "config.json").read_text())
    assert config["known_instructions"] == [TASK, *PHRASINGS]
    stored = load_file(ckpt / "model.safetensors")["known_instruction_embeddings"]
    assert stored.shape == (3, 384) and torch.allclose(stored.norm(dim=-1), torch.ones(3), atol=1e-5)

    policy = TCFMPPolicy.from_pretrained(ckpt).eval()
    assert torch.equal(policy.known_instruction_embeddings, stored)
    obs = {
        "observation.state": torch.rand(1, 2),
        "observation.environment_state": torch.rand(1, 16),
    }
    with caplog.at_level(logging.WARNING):
        policy.select_action({**obs, "task": ["Steer the gray T over to the green zone."]})
        policy.reset()
        policy.select_action({**obs, "task": ["Bake a chocolate cake."]})
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and "'Bake a chocolate cake.'" in warnings[0], warnings
