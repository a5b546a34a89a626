"""Table I's report (`benchmarks/report_comparison.py`): runs with settings other than the comparison's protocol
(`benchmarks/comparison_protocol.py`: every method at the mode config's learning rate, Diffusion Policy's
environment_state normalised) get a table of their own, titled by what differs, when they compare two methods or
more (one method's are a trial, named in a line); our numbers beside the paper's, with the pairs ranked the other
way round; the README's headline row."""

import json

import report_comparison
from benchmark_helpers import BENCH
from report_sections import Context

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


def test_a_rerun_of_a_seed_is_never_averaged_in(tmp_path):
    old, new = _run("sfp", 0, LR, 0.4), _run("sfp", 0, LR, 0.8)
    old["created_utc"], new["created_utc"] = "20261201T000000Z", "20261202T000000Z"
    text = "\n".join(report_comparison.comparison_sections([old, new], "R", tmp_path / "p.png", tmp_path / "B.md"))
    parts = text.split(f", {STATE_CONFIG['steps']} training steps")
    assert len(parts) == 2, "one method's superseded rerun: no table of its own"
    assert "| Streaming Flow Policy | 1 (0) |" in parts[1] and "| 80.0 (1 seed) |" in parts[1]
    line = next(line for line in text.splitlines() if line.startswith("Runs of a single method"))
    assert f"state sfp (superseded rerun) at {STATE_CONFIG['steps']} steps (superseded rerun; seeds 0)" in line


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
    runs = [_run("sfp", 0, LR, 0.8), _run("sfp", 1, LR, 0.6), _run("diffusion", 0, LR, 0.5)]
    runs += [_run("sfp", 2, LR, 0.1), _run("diffusion", 2, LR, 0.5)]
    for r in runs[3:]:
        r["checkpoints"] = r["checkpoints"] * 2  # 2 checkpoints x 2 rollouts, the others 1 x 2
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


def _checkpoints(rewards: list[float], success: list[float]) -> list[dict]:
    seeds = list(range(100000, 100002))
    return [
        {"avg_max_reward": r, "pc_success": p, "eval_ep_s": 1.0, "n_episodes": 2, "seeds": seeds}
        for r, p in zip(rewards, success, strict=True)
    ]


def test_the_paper_sits_beside_our_table_with_the_rankings_that_disagree(tmp_path):
    runs = []
    for seed, (fmp, dp) in enumerate(((0.90, 0.80), (0.92, 0.82), (0.91, 0.81))):
        for method, reward in (("fmp", fmp), ("diffusion", dp)):
            run = _run(method, seed, LR, reward)
            run["checkpoints"] = _checkpoints([reward], [50.0])
            runs.append(run)
    text = "\n".join(report_comparison.comparison_sections(runs, "R", tmp_path / "p.png", tmp_path / "B.md"))
    beside = text.split("### Beside the paper's Table I")[1].split("### Return by prompt")[0]
    assert "10 evaluations x 10 rollouts" in beside and "average above their maximum" in beside
    assert "| Flow Matching Policy (FMP) | 91.0 ± 1.0 (90.0-92.0) | 91.0 ± 1.0 (90.0-92.0) | 84.5 | 86.6 |" in beside
    assert "| TC-FMP, P2 | not run | not run | 97.2 | 89.2 | not run | 10 s |" in beside  # as printed
    # The paper ranks DP above FMP, ours FMP above DP: the one pair, with our difference and its verdict.
    assert "paper DP 91.8 > FMP 84.5; ours FMP 91.0 > DP 81.0." in beside
    assert "Ranked the other way round: 1 of 1 pairs: FMP - DP +10.0 ± 0.8 (higher" in beside
    assert "paper -7.3)" in beside
    assert (
        "Every checkpoint of every method is rolled out from the same gym-pusht seeds: 100000-100001 (test range)"
        in text
    )


def test_the_headline_row_is_the_protocol_tables_best_checkpoint_success(tmp_path):
    for seed, success in enumerate((60.0, 70.0)):
        for method in ("tcfmp_p1", "fmp"):
            run = _run(method, seed, LR, 0.9) | {"mode": "state"}
            run["checkpoints"] = _checkpoints([0.5, 0.9], [success - 20.0, success])
            path = tmp_path / "pusht" / "state" / method / f"seed{seed}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(run))
    (row,) = report_comparison.table_one_headline(Context(tmp_path, tmp_path / "BENCHMARKS.md"))
    assert row.heading == "Table I: PushT comparison"
    assert row.result == "best-checkpoint success %, TC-FMP P1 65.0 ± 7.1, FMP 65.0 ± 7.1 (2 training seeds each)"
    assert row.evaluation == "2 checkpoints x 2 episodes per seed, env seeds 100000-100001 (test range)"
    assert row.command.endswith("bash benchmarks/sweep.sh")
