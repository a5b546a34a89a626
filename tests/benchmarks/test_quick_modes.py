"""The PushT comparison pipeline end to end at its `--quick` budget: runner -> result file -> report.

Each quick run converts 3 episodes (once, shared), trains 4 steps at widths [16, 32], saves 2
checkpoints and rolls each out for 2 episodes of 50 steps in gym-pusht through LeRobot's eval code.
"""

import json
import math
import re
import sys
from pathlib import Path

import pytest
import report_comparison
import report_latency
import report_stats
from benchmark_helpers import BENCH, bench_env, run_script, run_sweep

RUNNER = BENCH / "pusht_comparison.py"
REPORT = BENCH / "report.py"
QUICK_METHODS = ("tcfmp_p1", "fmp", "sfp", "diffusion")
P1 = "Push the block to goal zone."


@pytest.fixture(scope="module")
def bench_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("bench")


@pytest.fixture(scope="module")
def quick_results(bench_dir) -> dict:
    """Run the three quick runs once for the module (lazily, in order); method -> result path."""
    return {}


def _quick_run(method: str, bench_dir: Path, cache: dict) -> Path:
    if method in cache:
        return cache[method]
    out = bench_dir / "results"
    cmd = [
        sys.executable,
        str(RUNNER),
        "--method",
        method,
        "--mode",
        "state",
        "--seed",
        "0",
        "--quick",
        "--out",
        str(out),
        "--data-root",
        str(bench_dir / "data"),
        "--work-dir",
        str(bench_dir / "work"),
    ]
    proc = run_script(cmd, timeout=300)
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    files = sorted((out / "pusht" / "state" / method).glob("*.json"))
    assert len(files) == 1, f"expected one result file for {method}, got {files}"
    cache[method] = files[0]
    return files[0]


def _check_schema(path: Path, method: str) -> dict:
    assert re.fullmatch(r"seed0_[^_/]+_\d{8}T\d{6}Z\.json", path.name), path.name
    assert not list(path.parent.glob("*.partial.json")), "the partial file must be removed after the run"
    r = json.loads(path.read_text())
    assert r["method"] == method and r["mode"] == "state" and r["seed"] == 0
    assert r["quick"] is True and r["complete"] is True
    assert r["steps"] == 4 and r["batch_size"] == 8 and r["n_checkpoints"] == 2 and r["save_freq"] == 2
    assert r["down_dims"] == [16, 32]
    if method == "sfp":
        assert r["policy_config"]["hidden_dims"] == [32, 32]
    else:
        assert r["policy_config"]["down_dims"] == [16, 32]
    assert isinstance(r["params"], int) and r["params"] > 0
    assert r["train_wall_s"] > 0 and r["eval_wall_s"] > 0
    assert r["train_command"][0] == "tcfmp-train" and "--seed=0" in r["train_command"]
    assert set(r["machine"]) >= {"hostname", "cpu_model", "cpu_cores", "torch", "device"}
    assert r["machine"]["device"] == "cpu"
    assert set(r["git"]) == {"commit", "dirty"}
    assert r["data"]["episodes"] == 3 and r["data"]["all_episodes"] is False
    assert Path(r["data"]["dataset_root"]).is_dir()
    assert r["eval"]["obs_type"] == "environment_state_agent_pos"
    assert r["eval"]["seeds"] == [100000, 100001] and r["eval"]["episodes_per_checkpoint"] == 2
    assert r["optimizer"]["lr"] > 0 and r["scheduler"] is not None
    assert [c["step"] for c in r["checkpoints"]] == [2, 4]
    for c in r["checkpoints"]:
        assert c["n_episodes"] == 2 and c["seeds"] == [100000, 100001]
        assert len(c["max_rewards"]) == len(c["sum_rewards"]) == len(c["successes"]) == 2
        assert all(0.0 <= x <= 1.0 for x in c["max_rewards"])
        assert 0.0 <= c["avg_max_reward"] <= 1.0
        assert math.isclose(c["avg_max_reward"], sum(c["max_rewards"]) / 2, rel_tol=1e-6, abs_tol=1e-9)
        assert 0.0 <= c["pc_success"] <= 100.0
        assert math.isclose(c["pc_success"], 100.0 * sum(c["successes"]) / 2)
        # Sum of per-step rewards in [0, 1] over at most 50 steps, and at least the episode's max.
        assert all(m - 1e-9 <= s <= 50.0 for m, s in zip(c["max_rewards"], c["sum_rewards"]))
        assert c["eval_s"] > 0 and math.isclose(c["eval_ep_s"], c["eval_s"] / 2, rel_tol=0.05)
        assert (Path(c["path"]) / "model.safetensors").is_file()
    return r


def test_quick_tcfmp_p1(bench_dir, quick_results):
    r = _check_schema(_quick_run("tcfmp_p1", bench_dir, quick_results), "tcfmp_p1")
    cfg = r["policy_config"]
    assert cfg["type"] == "tcfmp" and cfg["use_text"] is True and cfg["instruction"] == P1
    state_cfg = json.loads((BENCH.parent / "configs/pusht_state_cpu.json").read_text())["policy"]
    assert cfg["solver"] == state_cfg["solver"] and cfg["guidance_scale"] == state_cfg["guidance_scale"]
    assert cfg["cfg_drop_prob"] > 0
    assert r["instruction"] == P1


def test_quick_fmp(bench_dir, quick_results):
    r = _check_schema(_quick_run("fmp", bench_dir, quick_results), "fmp")
    cfg = r["policy_config"]
    assert cfg["type"] == "tcfmp" and cfg["use_text"] is False and cfg["cfg_drop_prob"] == 0
    # FMP samples exactly as TC-FMP does (solver and steps of configs/pusht_state_cpu.json).
    tcfmp_cfg = json.loads((BENCH.parent / "configs/pusht_state_cpu.json").read_text())["policy"]
    assert (cfg["solver"], cfg["num_inference_steps"]) == (tcfmp_cfg["solver"], tcfmp_cfg["num_inference_steps"])


def test_quick_sfp(bench_dir, quick_results):
    r = _check_schema(_quick_run("sfp", bench_dir, quick_results), "sfp")
    cfg = r["policy_config"]
    assert cfg["type"] == "sfp" and (cfg["horizon"], cfg["n_action_steps"], cfg["n_obs_steps"]) == (16, 8, 2)
    assert cfg["sigma0"] > 0 and cfg["start_from_state"] is True


def test_quick_diffusion(bench_dir, quick_results):
    r = _check_schema(_quick_run("diffusion", bench_dir, quick_results), "diffusion")
    cfg = r["policy_config"]
    assert cfg["type"] == "diffusion"
    assert (cfg["horizon"], cfg["n_action_steps"], cfg["n_obs_steps"]) == (16, 8, 2)
    assert cfg["noise_scheduler_type"] == "DDIM" and cfg["num_inference_steps"] == 2
    assert r["diffusion_inference_steps"] == 2
    assert cfg["pretrained_backbone_weights"] is None and cfg["use_group_norm"] is True
    assert cfg["normalization_mapping"]["ENV"] == "MIN_MAX"  # LeRobot's default leaves it raw


def test_resume_continues_a_quick_run_stopped_during_its_evaluation(bench_dir, quick_results, tmp_path):
    done = _quick_run("fmp", bench_dir, quick_results)
    finished = json.loads(done.read_text())
    assert Path(finished["train_dir"]).is_dir()
    # the state a session that ended after the first checkpoint's evaluation leaves behind
    stopped = {**finished, "complete": False, "checkpoints": finished["checkpoints"][:1]}
    del stopped["eval_wall_s"]
    target = tmp_path / "results" / "pusht" / "state" / "fmp"
    target.mkdir(parents=True)
    (target / done.name.replace(".json", ".partial.json")).write_text(json.dumps(stopped))
    cmd = [sys.executable, RUNNER, "--method", "fmp", "--mode", "state", "--seed", "0", "--quick"]
    cmd += ["--out", tmp_path / "results", "--data-root", bench_dir / "data", "--work-dir", tmp_path / "work"]
    proc = run_script([*cmd, "--resume"], timeout=300)
    assert proc.returncode == 0, proc.stderr[-6000:]
    assert "training skipped" in proc.stderr and "Training:" not in proc.stderr
    assert not (tmp_path / "work").exists()  # nothing trained
    r = _check_schema(target / done.name, "fmp")
    assert r["checkpoints"][0] == finished["checkpoints"][0]  # kept, not evaluated again
    assert r["resumed"][0]["checkpoints_done"] == [2]


def test_report_on_quick_results(bench_dir, quick_results, tmp_path):
    for method in QUICK_METHODS:
        _quick_run(method, bench_dir, quick_results)
    results = bench_dir / "results"
    # A killed run's partial file is not a result; a latency file is rendered generically.
    partial = results / "pusht" / "state" / "tcfmp_p2" / "seed0_host_20260101T000000Z.partial.json"
    partial.parent.mkdir(parents=True, exist_ok=True)
    partial.write_text(json.dumps({"method": "tcfmp_p2", "mode": "state", "complete": False, "checkpoints": []}))
    (results / "latency.json").write_text(
        json.dumps(
            [
                {
                    "name": "tcfmp-heun3",
                    "method": "tcfmp",
                    "size": "cpu",
                    "solver": "heun",
                    "steps": 3,
                    "passes_per_chunk": 6,
                    "median_ms": 12.5,
                    "p90_ms": 14.0,
                    "ratio_to_ddpm100": 0.07,
                },
            ]
        )
    )
    out = tmp_path / "BENCHMARKS.md"
    cmd = [sys.executable, str(REPORT), "--results", str(results), "--out", str(out), "--include-quick"]
    proc = run_script(cmd, timeout=120)
    assert proc.returncode == 0, proc.stderr[-4000:]
    text = out.read_text()
    state, image = text.split("## Image-based PushT")
    assert "ours, not in the paper" in state and "--quick" in state
    state_table = state.split("\nCells:")[0]  # the results table only
    rows = {line.split(" | ")[0].lstrip("| "): line for line in state_table.splitlines() if line.startswith("| ")}
    for label in (
        "TC-FMP, P1",
        "Flow Matching Policy (FMP)",
        "Streaming Flow Policy",
        "Diffusion Policy (LeRobot `diffusion`)",
    ):
        assert label in rows, f"missing row {label}"
        assert "| 1 (0) | 4 | 2 x 2 (50-step episodes) |" in rows[label], rows[label]
    for label in ("TC-FMP, P2", "TC-FMP, P3", "TC-FMP, P4"):
        assert "| not run |" in rows[label], rows[label]
    assert "1 per streamed action" in rows["Streaming Flow Policy"]
    assert "DDIM-2" in rows["Diffusion Policy (LeRobot `diffusion`)"]
    assert "fewer than 5 checkpoints" in state
    settings = state.split("Training settings")[1].split("Reproduce:")[0]
    diffusion_row = r"\| Diffusion Policy \(LeRobot `diffusion`\) \| \[16, 32\] \| [0-9.]+ M \| 8 \| adam \|"
    assert re.search(diffusion_row, settings)
    assert re.search(r"\| TC-FMP, P1 \| \[16, 32\] \| [0-9.]+ M \| 8 \| tcfmp_adamw \|", settings)  # fused AdamW
    # The paper's Table I beside ours (its numbers as printed), with the caveats.
    beside = text.split("### Beside the paper's Table I")[1].split("### Return by prompt")[0]
    assert "| 91.8 | 96.0 |" in beside and "| 84.5 | 86.6 |" in beside and "| 89.5 | 91.9 |" in beside
    assert "| 97.2 | 89.2 |" in beside and "10 evaluations x 10 rollouts" in beside and "P2 and P3" in beside
    assert "bash benchmarks/sweep.sh" in state and "--method tcfmp_p1 --mode state --seed S --quick" in state
    # Image mode: nothing ran.
    image_table = image.split("Reproduce:")[0]
    assert image_table.count("| not run |") == 7  # SFP included: implemented, not run
    # Latency table and plot.
    assert "## Inference latency" in text and "tcfmp-heun3" in text and "ratio_to_ddpm100" in text
    png = results / "return_by_prompt.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # The numbers: with one seed, the cell is the run's own mean of (all, < 5) checkpoints.
    r = json.loads(quick_results["tcfmp_p1"].read_text())
    expected = 100 * sum(c["avg_max_reward"] for c in r["checkpoints"]) / len(r["checkpoints"])
    assert f"| {expected:.1f} (1 seed) |" in rows["TC-FMP, P1"]

    # Without --include-quick the quick results are ignored.
    out2 = tmp_path / "B2.md"
    proc = run_script([sys.executable, REPORT, "--results", results, "--out", out2], timeout=120)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "from 1 result file " in out2.read_text() and "(1 seed)" not in out2.read_text()  # latency.json


def test_report_statistics():
    assert report_stats.top_k_mean([1, 2, 3]) == 2  # fewer than 5: mean of all
    assert report_stats.top_k_mean([0, 10, 9, 8, 7, 6, 1]) == 8  # mean of the 5 highest
    runs = []
    for seed, values in enumerate(([0.5, 0.9, 0.7], [0.6, 0.8, 1.0])):
        runs.append(
            {
                "seed": seed,
                "steps": 6,
                "batch_size": 8,
                "policy_config": {"type": "tcfmp"},
                "checkpoints": [
                    {"avg_max_reward": v, "pc_success": 100 * v, "eval_ep_s": 1.0, "n_episodes": 10} for v in values
                ],
            }
        )
    cell = report_comparison.aggregate(runs)
    assert math.isclose(cell["reward_top5"]["mean"], (70 + 80) / 2)
    assert math.isclose(cell["reward_best"]["mean"], (90 + 100) / 2)
    assert math.isclose(cell["reward_best"]["std"], math.sqrt(50))  # sample std of 90, 100
    assert (cell["reward_best"]["min"], cell["reward_best"]["max"]) == (90, 100)


def test_sweep_skips_finished_runs(tmp_path):
    out = tmp_path / "results"
    done = out / "pusht" / "state" / "fmp"
    done.mkdir(parents=True)
    config = json.loads((BENCH.parent / "configs/pusht_state_cpu.json").read_text())
    lr = config["policy"]["optimizer_lr"]
    budget = {"method": "fmp", "steps": 20, "n_checkpoints": 2, "optimizer": {"lr": lr},
              "batch_size": config["batch_size"], "down_dims": config["policy"]["down_dims"],
              "eval": {"episodes_per_checkpoint": 3}}  # fmt: skip
    (done / "seed0_host_20260101T000000Z.json").write_text(json.dumps(budget, indent=2))
    (done / "seed1_host_20260101T000000Z.partial.json").write_text(json.dumps(budget, indent=2))
    # a finished run at another budget (e.g. the 4000-step early-training runs) does not count either
    (done / "seed1_host_20250101T000000Z.json").write_text(json.dumps({**budget, "steps": 4000}, indent=2))
    # nor one at another learning rate (the protocol's: the config's, every method)
    other_lr = {**budget, "method": "diffusion", "optimizer": {"lr": lr / 10}}
    other_lr["policy_config"] = {"normalization_mapping": {"ENV": "MIN_MAX"}}
    (done.parent / "diffusion").mkdir()
    (done.parent / "diffusion" / "seed0_host_20260101T000000Z.json").write_text(json.dumps(other_lr, indent=2))
    proc = run_sweep(
        OUT=str(out),
        SEEDS="0 1",
        METHODS="fmp diffusion",
        PYTHON="echo",
        REPORT="0",
        STEPS="20",
        CHECKPOINTS="2",
        EPISODES="3",
    )
    launched = [line for line in proc.stdout.splitlines() if "pusht_comparison.py" in line]
    assert len(launched) == 3, launched  # fmp seed 0 is done; a partial or other-budget file does not count
    assert not any("--method fmp --seed 0 " in line for line in launched)
    assert any("--method fmp --seed 1 " in line for line in launched)
    assert any("--method diffusion --seed 0 " in line for line in launched)  # the other lr: run again
    for line in launched:
        assert "--steps 20" in line and "--checkpoints 2" in line and "--episodes 3" in line, line
        assert "--resume" in line, line  # a run stopped during its evaluation is continued, not trained again


def test_report_differences_against_spread():
    a = {"mean": 60.0, "std": 3.0, "n": 3, "min": 57.0, "max": 63.0}
    b = {"mean": 50.0, "std": 4.0, "n": 3, "min": 46.0, "max": 54.0}
    d = report_stats.difference(a, b)
    assert math.isclose(d["diff"], 10.0)
    assert math.isclose(d["se"], math.sqrt(9 / 3 + 16 / 3))  # Welch standard error of the difference
    assert report_stats.verdict(d).startswith("higher")
    assert report_stats.verdict(report_stats.difference(b, a)).startswith("lower")
    close = dict(a, mean=52.0)
    assert report_stats.verdict(report_stats.difference(close, b)).startswith("within the spread")
    one_seed = {"mean": 60.0, "std": None, "n": 1, "min": 60.0, "max": 60.0}
    assert report_stats.difference(one_seed, b)["se"] is None
    assert "not measured" in report_stats.verdict(report_stats.difference(one_seed, b))


def test_report_latency_ratios():
    rows = [
        {"name": "DP DDPM-100", "method": "diffusion", "size": "ours", "steps": 100, "median_ms": 500.0},
        {"name": "FMP Euler-2", "method": "fmp", "size": "ours", "steps": 2, "median_ms": 20.0},
        {"name": "TC-FMP Heun-2", "method": "tcfmp", "size": "ours", "solver": "heun", "steps": 2, "median_ms": 50.0},
        {"name": "TC-FMP Heun-3", "method": "tcfmp", "size": "ours", "solver": "heun", "steps": 3, "median_ms": 70.0},
    ]
    lines = report_latency.latency_ratios(rows)
    assert "| ours | TC-FMP Heun-2 | 50.0 | 0.100 | 20.0 | 2.50 |" in lines
    assert "| ours | TC-FMP Heun-3 | 70.0 | 0.140 | not measured | not measured |" in lines


def test_sweep_refuses_flags_the_protocol_fixes():
    env = bench_env(EXTRA_ARGS="--lr 1e-3", PYTHON="echo", REPORT="0", STEPS="20")
    proc = run_script(["bash", BENCH / "sweep.sh"], timeout=60, env=env)
    assert proc.returncode == 2 and "EXTRA_ARGS sets --lr" in proc.stderr and "pusht_comparison" not in proc.stdout
