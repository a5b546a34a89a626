"""Table I's report (`benchmarks/report_comparison.py`): runs with settings other than the comparison's protocol
(`benchmarks/comparison_protocol.py`: every method at the mode config's learning rate, Diffusion Policy's
environment_state normalised) get a table of their own, titled by what differs."""

import json
import sys

from benchmark_helpers import BENCH

sys.path.insert(0, str(BENCH))
import report_comparison  # noqa: E402

STATE_CONFIG = json.loads((BENCH.parent / "configs/pusht_state_cpu.json").read_text())
LR = STATE_CONFIG["policy"]["optimizer_lr"]


def _run(method: str, seed: int, lr: float, reward: float, env_norm: str = "MIN_MAX") -> dict:
    cfg = {"type": "diffusion" if method == "diffusion" else "sfp", "normalization_mapping": {"ENV": env_norm}}
    checkpoint = {"avg_max_reward": reward, "pc_success": 0.0, "eval_ep_s": 1.0, "n_episodes": 2}
    return {
        "method": method, "mode": "state", "seed": seed, "steps": int(STATE_CONFIG["steps"]), "batch_size": 128,
        "optimizer": {"lr": lr}, "policy_config": cfg, "checkpoints": [checkpoint], "command": ["python", "x"],
    }  # fmt: skip


def test_runs_at_another_lr_get_their_own_table(tmp_path):
    runs = [
        _run("sfp", 0, LR, 0.8),
        _run("sfp", 0, 1e-4, 0.4),
        _run("diffusion", 0, LR, 0.7),
        _run("diffusion", 1, LR, 0.3, env_norm="IDENTITY"),
    ]
    text = "\n".join(report_comparison.comparison_sections(runs, "R", tmp_path / "p.png", tmp_path / "B.md"))
    steps = STATE_CONFIG["steps"]
    parts = text.split(f", {steps} training steps")
    assert len(parts) == 3, "one table at the protocol's settings, one for the others"
    main, other = parts[1], parts[2]
    assert main.startswith("\n") and "| Streaming Flow Policy | 1 (0) |" in main and "| 80.0 (1 seed) |" in main
    assert "| Diffusion Policy (LeRobot `diffusion`) | 1 (0) |" in main and "| 70.0 (1 seed) |" in main
    assert other.startswith("; settings other than the comparison's (lr, environment_state")
    assert "| Streaming Flow Policy | 1 (0) |" in other and "| 40.0 (1 seed) |" in other
    assert "| Diffusion Policy (LeRobot `diffusion`) | 1 (1) |" in other
