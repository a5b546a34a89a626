"""The insertion comparison (Table II) end to end at its `--quick` budget: runner -> result file ->
reference returns -> report section, plus the sweep's resume logic for TASK=insertion.

The quick runs record 3 demonstrations (once, shared), train 4 steps at widths [16, 32] into 2 checkpoints
and roll each out for 2 episodes of 30 steps through LeRobot's eval code. TC-FMP P2 exercises the
per-prompt dataset variant, Diffusion Policy the state copied as environment state.
"""

import json
import math
import sys
from pathlib import Path

from benchmark_helpers import BENCH, run_checked as _run, run_sweep

from lerobot_tcfmp.benchmarking.insertion import normalised_return

P2 = "Insert the white dynamic adapter into the black stationary adapter."
P2_FLAGS = ["--horizons", "2", "8", "4", "--noise-temperature", "0.5", "--lr", "0.002", "--guidance-scale", "1.5",
            "--episode-clock"]  # fmt: skip


def _check_run(path: Path, method: str, horizons: tuple[int, int, int] = (16, 24, 4)) -> dict:
    """Checks one quick run's file; `horizons` default: configs/insertion_state_cpu.json's (H_o 16, H_p 24, H_a 4)."""
    r = json.loads(path.read_text())
    assert (r["benchmark"], r["task"], r["method"], r["noise"], r["seed"]) == (
        "insertion_comparison",
        "insertion",
        method,
        "low",
        0,
    )
    assert r["quick"] is True and r["complete"] is True and r["steps"] == 4 and r["n_checkpoints"] == 2
    assert r["horizons"] == dict(zip(("n_obs_steps", "horizon", "n_action_steps"), horizons, strict=True))
    cfg = r["policy_config"]
    assert (cfg["n_obs_steps"], cfg["horizon"], cfg["n_action_steps"]) == horizons  # what the run trained
    assert set(r["machine"]) >= {"hostname", "cpu_model", "cpu_cores", "torch"} and set(r["git"]) == {"commit", "dirty"}
    # Demonstrations: seeds 0..attempts-1; evaluation: seeds 100000.. that the generator never used.
    gen = r["data"]["generation"]
    assert gen["kept"] == 3 and gen["seeds"] == [0, gen["attempts"] - 1]
    assert r["eval"]["seeds"] == [100000, 100001] and gen["seeds"][1] < 100000
    assert r["eval"]["env_config"]["noise"] == "low" and r["eval"]["max_episode_steps"] == 30
    assert [c["step"] for c in r["checkpoints"]] == [2, 4]
    for c in r["checkpoints"]:
        assert c["seeds"] == [100000, 100001] and len(c["sum_rewards"]) == len(c["successes"]) == 2
        # 30 steps of tracking reward in [-2, 0] per step; no success in 30 steps.
        assert all(-60.0 <= x <= 0.0 for x in c["sum_rewards"]) and c["pc_success"] == 0.0
        assert math.isclose(c["avg_sum_reward"], sum(c["sum_rewards"]) / 2, rel_tol=1e-6)
        assert c["eval_ep_s"] > 0
    return r


def test_quick_tcfmp_p2_trains_on_the_p2_dataset_and_is_evaluated_with_p2(insertion_bench):
    r = _check_run(insertion_bench["tcfmp_p2"], "tcfmp_p2", horizons=(2, 8, 4))
    assert r["noise_temperature"] == 0.5 and r["policy_config"]["noise_temperature"] == 0.5
    assert r["episode_clock_fps"] == 50 and r["policy_config"]["episode_clock_fps"] == 50  # trained with the clock
    assert r["policy_config"]["optimizer_lr"] == 0.002 and r["policy_config"]["guidance_scale"] == 1.5
    assert r["policy_config"]["type"] == "tcfmp" and r["policy_config"]["instruction"] is None  # the dataset's task
    assert r["instruction"] == P2 and r["eval"]["env_config"]["instruction"] == P2
    assert r["eval"]["env_config"]["obs_type"] == "state"
    assert r["data"]["variant"] == "p2" and Path(r["data"]["dataset_root"]).name == "p2"
    assert list(r["policy_config"]["input_features"]) == ["observation.state"]  # state-only TC-FMP
    trained_on = json.loads((Path(r["checkpoints"][0]["path"]) / "train_config.json").read_text())["dataset"]["root"]
    assert trained_on.endswith("/p2")


def test_quick_diffusion_sees_the_state_as_environment_state(insertion_bench):
    r = _check_run(insertion_bench["diffusion"], "diffusion")
    assert r["noise_temperature"] is None
    cfg = r["policy_config"]
    assert cfg["type"] == "diffusion" and cfg["noise_scheduler_type"] == "DDIM"
    assert set(cfg["input_features"]) == {"observation.state", "observation.environment_state"}
    assert r["eval"]["env_config"]["obs_type"] == "environment_state_agent_pos"
    assert r["data"]["variant"] == "dp"


def test_quick_reference_and_normalised_return(insertion_bench):
    ref = json.loads(insertion_bench["reference"].read_text())
    assert ref["quick"] is True and ref["seeds"] == [100000, 100001] and ref["episode_length"] == 30
    for key in ("do_nothing", "expert"):
        assert len(ref[key]["returns"]) == 2 and all(-60.0 <= x <= 0.0 for x in ref[key]["returns"])
    # The expert tracks the reference it was built from; doing nothing falls behind it.
    assert ref["expert"]["mean_return"] > ref["do_nothing"]["mean_return"]
    zero, best = ref["do_nothing"]["returns"], ref["expert"]["returns"]
    seeds = ref["seeds"]
    assert math.isclose(normalised_return(zero, seeds, ref), 0.0, abs_tol=1e-9)
    assert math.isclose(normalised_return(best, seeds, ref), 100.0)
    half = [(a + b) / 2 for a, b in zip(zero, best)]
    assert math.isclose(normalised_return(half, seeds, ref), 50.0)
    assert normalised_return(zero, [5, 6], ref) is None  # seeds the reference lacks


def test_report_renders_table_ii(insertion_bench, tmp_path):
    out = tmp_path / "BENCHMARKS.md"
    _run(
        [
            sys.executable,
            str(BENCH / "report.py"),
            "--results",
            str(insertion_bench["out"]),
            "--out",
            str(out),
            "--include-quick",
        ],
        timeout=120,
    )
    section = out.read_text().split("## Table II: bimanual insertion comparison")[1].split("\n## ")[0]
    low, high = section.split("### Noise high")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in low.splitlines() if line.startswith("| ")}
    for label in ("TC-FMP, P2", "Diffusion Policy (LeRobot `diffusion`), DDIM-2"):  # the quick run's sampler
        assert "| 1 (0) | 4 | 2 x 2 |" in rows[label] and "not measured" not in rows[label], rows[label]
    for label in ("TC-FMP, P1", "TC-FMP, P4", "Flow Matching Policy (FMP)", "Streaming Flow Policy"):
        assert "| not run |" in rows[label]
    assert "| cut for CPU time |" in rows["TC-FMP, P3"]  # P2/P3 are cut from the sweep
    # The normalised return printed for P2 is the mean over its (2 < 5) checkpoints, against the reference.
    r = json.loads(insertion_bench["tcfmp_p2"].read_text())
    ref = json.loads(insertion_bench["reference"].read_text())
    expected = sum(normalised_return(c["sum_rewards"], c["seeds"], ref) for c in r["checkpoints"]) / 2
    assert f"| {expected:.1f} (1 seed) |" in rows["TC-FMP, P2"]
    assert "Normalised return not measured" in high and high.count("| not run |") >= 5
    assert "--quick" in low and "P4 - TC-FMP, P1" in low
    png = insertion_bench["out"] / "insertion" / "table2.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


SAMPLER_KEYS = ("use_ema", "ema_decay", "solver", "num_inference_steps")


def test_sweep_insertion_skips_finished_runs(tmp_path):
    out = tmp_path / "results"
    config = json.loads((BENCH.parent / "configs/insertion_state_cpu.json").read_text())
    policy = config["policy"]
    horizons = {k: policy[k] for k in ("n_obs_steps", "horizon", "n_action_steps")}
    finished = {"method": "fmp", "task": "insertion", "steps": 20, "n_checkpoints": 5, "horizons": horizons,
                "optimizer": {"lr": policy["optimizer_lr"]}, "batch_size": config["batch_size"],
                "down_dims": policy["down_dims"],
                "eval": {"start_seed": 100000, "episodes_per_checkpoint": 3, "max_episode_steps": 300},
                "data": {"train_data": None, "episodes": 200, "generation": {"format": 2}},
                "noise_temperature": policy["noise_temperature"],
                "policy_config": {k: policy[k] for k in SAMPLER_KEYS}}  # fmt: skip
    other_horizons = {**finished, "horizons": {**horizons, "n_action_steps": horizons["n_action_steps"] + 1}}
    for noise, name, result in (
        ("low", "seed0_host_20260101T000000Z.json", finished),
        ("low", "seed1_host_20260101T000000Z.partial.json", finished),  # unfinished
        ("high", "seed0_host_20260101T000000Z.json", other_horizons),  # another budget: run again
    ):
        (out / "insertion" / noise / "fmp").mkdir(parents=True, exist_ok=True)
        (out / "insertion" / noise / "fmp" / name).write_text(json.dumps(result, indent=2))
    proc = run_sweep(
        TASK="insertion", OUT=str(out), SEEDS="0 1", METHODS="fmp", PYTHON="echo", REPORT="0", STEPS="20", EPISODES="3"
    )
    launched = [line for line in proc.stdout.splitlines() if "insertion_comparison.py" in line]
    assert len(launched) == 3, launched  # (low, seed 0) is done; (high, 0), (low, 1), (high, 1) are not
    assert not any("--seed 0 --noise low " in line for line in launched)
    assert any("--seed 0 --noise high " in line for line in launched)
    for line in launched:
        assert "--checkpoints 5" in line and "--episodes 3" in line and "--steps 20" in line, line


def test_demonstrations_of_an_older_format_are_recorded_again(tmp_path):
    import insertion_comparison

    from lerobot_tcfmp.data.insertion_demos import DEMO_FORMAT

    old = tmp_path / "insertion_low_2ep"
    (old / "base").mkdir(parents=True)
    (old / "generation.json").write_text(json.dumps({"seeds": [0, 1], "kept": 2}))  # no "format": raw actions
    data = insertion_comparison.ensure_datasets(tmp_path, "low", 2)
    assert data["record"]["format"] == DEMO_FORMAT and data["record"]["kept"] == 2
    assert json.loads((old / "generation.json").read_text())["format"] == DEMO_FORMAT
    assert (data["roots"]["p3"] / "meta" / "info.json").is_file()
