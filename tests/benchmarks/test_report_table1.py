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
        "method": method, "mode": "state", "seed": seed, "steps": int(STATE_CONFIG["steps"]),
        "batch_size": STATE_CONFIG["batch_size"], "down_dims": STATE_CONFIG["policy"]["down_dims"],
        "optimizer": {"lr": lr}, "policy_config": cfg, "checkpoints": [checkpoint], "command": ["python", "x"],
    }  # fmt: skip


def test_runs_at_another_lr_get_their_own_table(tmp_path):
    runs = [
        _run("sfp", 0, LR, 0.8),
        _run("sfp", 0, 1e-4, 0.4),
        _run("sfp", 1, 2e-4, 0.2),
        _run("diffusion", 0, LR, 0.7),
        _run("diffusion", 1, LR, 0.3, env_norm="IDENTITY"),
    ]
    text = "\n".join(report_comparison.comparison_sections(runs, "R", tmp_path / "p.png", tmp_path / "B.md"))
    steps = STATE_CONFIG["steps"]
    parts = text.split(f", {steps} training steps")
    assert len(parts) == 3, "one table at the protocol's settings, one for the others"
    main, other = parts[1:]
    assert main.startswith("\n") and "| Streaming Flow Policy | 1 (0) |" in main and "| 80.0 (1 seed) |" in main
    assert "| Diffusion Policy (LeRobot `diffusion`) | 1 (0) |" in main and "| 70.0 (1 seed) |" in main
    title = other.splitlines()[0]
    assert title.startswith("; settings other than the comparison's (") and "lr: 0.0001, protocol" in title
    assert "environment_state: 'IDENTITY', protocol 'MIN_MAX'" in title
    assert "| Diffusion Policy (LeRobot `diffusion`) | 1 (1) |" in other and "| IDENTITY |" in other
    # the two SFP runs differ from each other (lr 1e-4, 2e-4): a row each, never one average
    assert "| sfp (lr: 0.0001, protocol" in other and "| sfp (lr: 0.0002, protocol" in other
    assert "| Streaming Flow Policy | 2 " not in other


def test_a_rerun_of_a_seed_is_a_row_of_its_own(tmp_path):
    old, new = _run("sfp", 0, LR, 0.4), _run("sfp", 0, LR, 0.8)
    old["created_utc"], new["created_utc"] = "20261201T000000Z", "20261202T000000Z"
    text = "\n".join(report_comparison.comparison_sections([old, new], "R", tmp_path / "p.png", tmp_path / "B.md"))
    main, other = text.split(f", {STATE_CONFIG['steps']} training steps")[1:]
    assert "| Streaming Flow Policy | 1 (0) |" in main and "| 80.0 (1 seed) |" in main
    assert other.splitlines()[0] == "; settings other than the comparison's (superseded rerun)"
    assert "| sfp (superseded rerun) | 1 (0) |" in other and "| 40.0 (1 seed) |" in other


def test_differences_are_taken_on_shared_seeds():
    import report_stats

    a = report_stats.spread([10.0, 50.0], [0, 1])
    b = report_stats.spread([20.0], [0])
    d = report_stats.difference(b, a)
    assert d["diff"] == 10.0 and d["seeds"] == [0] and d["se"] is None
    assert report_stats.verdict(report_stats.difference(b, report_stats.spread([5.0], [3]))) == "no seed in common"
    # 3 seeds a side, equal spreads: Welch's df = 4, so 95 % needs 2.8 SE, not 2
    x, y = report_stats.spread([61.0, 60.0, 59.0], [0, 1, 2]), report_stats.spread([55.0, 57.0, 56.0], [0, 1, 2])
    d = report_stats.difference(x, y)
    assert abs(d["df"] - 4.0) < 1e-9 and "95 % needs 2.8 SE" in report_stats.verdict(d)
    assert report_stats.verdict(d).startswith("higher")


def test_a_run_evaluated_with_another_budget_is_not_averaged_in(tmp_path):
    runs = [_run("sfp", 0, LR, 0.8), _run("sfp", 1, LR, 0.6), _run("sfp", 2, LR, 0.1)]
    runs[2]["checkpoints"] = runs[2]["checkpoints"] * 2  # 2 checkpoints x 2 rollouts, the others 1 x 2
    text = "\n".join(report_comparison.comparison_sections(runs, "R", tmp_path / "p.png", tmp_path / "B.md"))
    main, other = text.split(f", {STATE_CONFIG['steps']} training steps")[1:]
    assert "| Streaming Flow Policy | 2 (0, 1) |" in main and "| 70.0 ± 14.1" in main
    assert other.splitlines()[0] == "; settings other than the comparison's (evaluation: 2 x 2, table's 1 x 2)"
    assert "| Streaming Flow Policy | 1 (2) |" in other and "| 10.0 (1 seed) |" in other


def test_the_table_names_each_runs_cpu_when_they_differ(tmp_path):
    runs = [_run("sfp", 0, LR, 0.8), _run("sfp", 1, LR, 0.6), _run("diffusion", 0, LR, 0.7)]
    for r in runs:
        r["machine"] = {"cpu_model": "Intel Xeon"}
    text = "\n".join(report_comparison.comparison_sections(runs, "R", tmp_path / "p.png", tmp_path / "B.md"))
    assert "more than one machine" not in text, "one CPU: no note"
    runs[1]["machine"] = {"cpu_model": "AMD EPYC"}
    text = "\n".join(report_comparison.comparison_sections(runs, "R", tmp_path / "p.png", tmp_path / "B.md"))
    note = next(line for line in text.splitlines() if "more than one machine" in line)
    assert "Streaming Flow Policy: AMD EPYC (seed 1); Intel Xeon (seed 0)" in note
    assert "Diffusion Policy (LeRobot `diffusion`): Intel Xeon (seed 0)" in note
