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

import pytest
from benchmark_helpers import BENCH, run_script, run_sweep

from lerobot_tcfmp.benchmarking.insertion import normalised_return

P2 = "Insert the white dynamic adapter into the black stationary adapter."
P2_FLAGS = ["--horizons", "2", "8", "4", "--noise-temperature", "0.5", "--lr", "0.002", "--guidance-scale", "1.5",
            "--episode-clock"]  # fmt: skip


def _run(cmd: list[str], timeout: int = 600) -> None:
    proc = run_script(cmd, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"


@pytest.fixture(scope="module")
def bench(tmp_path_factory) -> dict:
    """Two quick runs (tcfmp_p2 with its horizons, noise temperature, lr, w and the episode clock given, diffusion
    with the config's) and a quick reference; paths of their files."""
    root = tmp_path_factory.mktemp("insertion_bench")
    out = root / "results"
    files = {}
    for method, extra in (
        (
            "tcfmp_p2",
            P2_FLAGS,
        ),
        ("diffusion", []),
    ):
        _run(
            [
                sys.executable,
                str(BENCH / "insertion_comparison.py"),
                "--task",
                "insertion",
                "--method",
                method,
                "--noise",
                "low",
                "--seed",
                "0",
                "--quick",
                "--out",
                str(out),
                "--data-root",
                str(root / "data"),
                "--work-dir",
                str(root / "work"),
                *extra,
            ]
        )
        found = sorted((out / "insertion" / "low" / method).glob("*.json"))
        assert len(found) == 1 and not found[0].name.endswith(".partial.json"), found
        files[method] = found[0]
    _run([sys.executable, str(BENCH / "insertion_reference.py"), "--noise", "low", "--quick", "--out", str(out)])
    files["reference"] = out / "insertion" / "reference_low.json"
    files["out"], files["data"] = out, root / "data"
    return files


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


def test_quick_tcfmp_p2_trains_on_the_p2_dataset_and_is_evaluated_with_p2(bench):
    r = _check_run(bench["tcfmp_p2"], "tcfmp_p2", horizons=(2, 8, 4))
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


def test_quick_diffusion_sees_the_state_as_environment_state(bench):
    r = _check_run(bench["diffusion"], "diffusion")
    assert r["noise_temperature"] is None
    cfg = r["policy_config"]
    assert cfg["type"] == "diffusion" and cfg["noise_scheduler_type"] == "DDIM"
    assert set(cfg["input_features"]) == {"observation.state", "observation.environment_state"}
    assert r["eval"]["env_config"]["obs_type"] == "environment_state_agent_pos"
    assert r["data"]["variant"] == "dp"


def test_quick_reference_and_normalised_return(bench):
    ref = json.loads(bench["reference"].read_text())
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


def test_report_renders_table_ii(bench, tmp_path):
    out = tmp_path / "BENCHMARKS.md"
    _run(
        [
            sys.executable,
            str(BENCH / "report.py"),
            "--results",
            str(bench["out"]),
            "--out",
            str(out),
            "--include-quick",
        ],
        timeout=120,
    )
    section = out.read_text().split("# Bimanual insertion comparison (TC-FMP paper, Table II)")[1]
    low, high = section.split("### Noise high")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in low.splitlines() if line.startswith("| ")}
    for label in ("TC-FMP, P2", "Diffusion Policy (LeRobot `diffusion`), DDIM-2"):  # the quick run's sampler
        assert "| 1 (0) | 4 | 2 x 2 |" in rows[label] and "not measured" not in rows[label], rows[label]
    for label in ("TC-FMP, P1", "TC-FMP, P4", "Flow Matching Policy (FMP)", "Streaming Flow Policy"):
        assert "| not run |" in rows[label]
    assert "| cut for CPU time |" in rows["TC-FMP, P3"]  # P2/P3 are cut from the sweep
    # The normalised return printed for P2 is the mean over its (2 < 5) checkpoints, against the reference.
    r = json.loads(bench["tcfmp_p2"].read_text())
    ref = json.loads(bench["reference"].read_text())
    expected = sum(normalised_return(c["sum_rewards"], c["seeds"], ref) for c in r["checkpoints"]) / 2
    assert f"| {expected:.1f} (1 seed) |" in rows["TC-FMP, P2"]
    assert "Normalised return not measured" in high and high.count("| not run |") >= 5
    assert "--quick" in low and "P4 - TC-FMP, P1" in low
    png = bench["out"] / "insertion" / "table2.png"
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


def test_recipe_table_lists_the_config_run_and_the_recipe_trials(tmp_path):
    sys.path.insert(0, str(BENCH))
    import report_insertion

    def run(seed: int, horizons: tuple[int, int, int], temperature: float | None, successes: list[float]) -> dict:
        return {
            "seed": seed,
            "horizons": dict(zip(("n_obs_steps", "horizon", "n_action_steps"), horizons, strict=True)),
            "noise_temperature": temperature,
            "down_dims": [32, 64, 128],
            "batch_size": 64,
            "policy_config": {"optimizer_lr": 0.001, "guidance_scale": 3.0},
            "checkpoints": [{"step": 1000 * (i + 1), "pc_success": s} for i, s in enumerate(successes)],
            "eval": {"episodes_per_checkpoint": 50},
            "train_wall_s": 600.0,
            "git": {"commit": "abcdef0123"},
        }

    trial = tmp_path / "recipe_insertion" / "h8_t0" / "insertion" / "low" / "tcfmp_p1"
    trial.mkdir(parents=True)
    dagger_run = dict(run(1, (8, 16, 4), 0.0, [10.0, 40.0]), data={"generation": {"format": 2}, "train_data": {}})
    dagger_run["data"]["train_data"] = {"root": "/x", "episodes": 5, "frames": 9}
    dagger_run["policy_config"] = {**dagger_run["policy_config"], "use_ema": True, "ema_decay": 0.999,
                                   "episode_clock_fps": 50}  # fmt: skip
    (trial / "seed1_host_20260101T000000Z.json").write_text(json.dumps(dagger_run))
    lines = report_insertion.recipe_table(tmp_path, [run(0, (4, 16, 8), None, [0.0, 2.0])])
    rows = [line for line in lines if line.startswith("| config") or line.startswith("| h8_t0")]
    assert rows == [
        "| config | demos v1 | 0 | 32/64/128 | 64 | 0.001 | off | off | 4 / 16 / 8 | 1 | 3 | 1k, 2k | 50 | 0 / 2 | 2 "
        "| 10.0 | abcdef0 |",
        "| h8_t0 | demos v2 + DAgger | 1 | 32/64/128 | 64 | 0.001 | 0.999 | 50 Hz | 8 / 16 / 4 | 0 | 3 | 1k, 2k | 50 "
        "| 10 / 40 "
        "| 40 | 10.0 | abcdef0 |",
    ]
    assert not any(line.startswith("| h8_t0 | 1/2") for line in lines)  # one seed: no summary row
    assert report_insertion.recipe_table(tmp_path / "none", []) == []

    # A second seed of the same recipe gives it a summary row: per checkpoint over the seeds, and the last
    # checkpoint's 100-episode rollouts once insertion_failures.py has them for every seed.
    (trial / "seed2_host_20260101T000000Z.json").write_text(json.dumps({**dagger_run, "seed": 2, "checkpoints": [
        {"step": 1000, "pc_success": 30.0}, {"step": 2000, "pc_success": 60.0}]}))  # fmt: skip
    failures = tmp_path / "insertion" / "failures"
    failures.mkdir(parents=True)
    ok = {"success": True, "failure": None, "xy_mm": [9.0, 1.0], "height_mm": [40.0, 0.2], "slip_mm": 30.0}
    away = {"success": False, "failure": None, "xy_mm": [30.0, 20.0], "height_mm": [40.0, 5.0], "slip_mm": 50.0}
    (failures / "h8_t0_seed1_2k.json").write_text(
        json.dumps({"policy_overrides": {}, "per_episode": [ok, ok, ok, away]})
    )
    summary = [line for line in report_insertion.recipe_table(tmp_path, []) if line.startswith("| h8_t0 | 1/2")]
    assert summary == ["| h8_t0 | 1/2 | 1k: 20 ± 14 (10-30); 2k: 50 ± 14 (40-60) | 50 ± 14 (40-60) | not measured |  |"]
    (failures / "h8_t0_seed2_2k.json").write_text(json.dumps({"policy_overrides": {}, "per_episode": [ok, away]}))
    summary = [line for line in report_insertion.recipe_table(tmp_path, []) if line.startswith("| h8_t0 | 1/2")]
    assert summary[0].endswith("| 62.5 ± 17.7 (50.0-75.0) | 2k / 2k |"), summary
    # The recipe's own final rollouts (its rule chose seed 2's 1k checkpoint) win over the last checkpoint's;
    # rollouts with overrides never count.
    seed2 = json.loads((trial / "seed2_host_20260101T000000Z.json").read_text())
    seed2["checkpoints"][0]["path"] = "/runs/seed2/001000/pretrained_model"
    (trial / "seed2_host_20260101T000000Z.json").write_text(json.dumps(seed2))
    final = {"policy_overrides": {}, "checkpoint": "/runs/seed2/001000/pretrained_model", "per_episode": [ok] * 4}
    (failures / "h8_t0_seed2_final.json").write_text(json.dumps(final))
    overridden = {**final, "policy_overrides": {"noise_temperature": 1}}
    (failures / "h8_t0_seed1_final.json").write_text(json.dumps(overridden))
    summary = [line for line in report_insertion.recipe_table(tmp_path, []) if line.startswith("| h8_t0 | 1/2")]
    assert summary[0].endswith("| 87.5 ± 17.7 (75.0-100.0) | 2k / 1k |"), summary
    assert report_insertion.episodes_cell({"eval": {"episodes_per_checkpoint": 50}}) == "50"
    validation = {"eval": {"episodes_per_checkpoint": 50, "start_seed": 200000}}
    assert report_insertion.episodes_cell(validation) == "50, validation seeds 200000..."


def test_noise_split_rolls_one_checkpoint_out_under_each_half_of_the_noise(bench, tmp_path):
    sys.path.insert(0, str(BENCH))
    import insertion_noise_split as ns
    import report_insertion

    model = json.loads(bench["tcfmp_p2"].read_text())["checkpoints"][-1]["path"]
    argv = ["--checkpoint", model, "--name", "quick", "--episodes", "2", "--eval-batch-size", "2",
            "--episode-length", "10", "--instruction", "P2", "--override", "n_action_steps=2",
            "--out", str(tmp_path)]  # fmt: skip
    assert ns.main(argv) == 0
    r = json.loads((tmp_path / "insertion" / "noise_split" / "quick.json").read_text())
    assert list(r["conditions"]) == ["none", "action", "observation", "both"]
    assert r["policy_overrides"] == {"n_action_steps": 2}
    for c in r["conditions"].values():
        assert c["seeds"] == [100000, 100001] and len(c["sum_rewards"]) == 2 and c["pc_success"] == 0.0
    rows = [line for line in report_insertion.noise_split_table(tmp_path) if line.startswith("| quick |")]
    assert len(rows) == 1 and "n_action_steps=2" in rows[0]
    with pytest.raises(SystemExit, match="no config.json"):
        ns.main(["--checkpoint", str(tmp_path), "--name", "x", "--out", str(tmp_path)])


def test_failures_classifies_every_episode_of_a_checkpoint(bench, tmp_path):
    sys.path.insert(0, str(BENCH))
    import insertion_failures as fl
    import report_insertion

    from lerobot_tcfmp.benchmarking.insertion_failures import CLASSES

    model = json.loads(bench["tcfmp_p2"].read_text())["checkpoints"][-1]["path"]
    argv = ["--checkpoint", model, "--name", "quick", "--episodes", "2", "--eval-batch-size", "2",
            "--episode-length", "10", "--instruction", "P2", "--override", "n_action_steps=2",
            "--out", str(tmp_path)]  # fmt: skip
    assert fl.main(argv) == 0
    r = json.loads((tmp_path / "insertion" / "failures" / "quick.json").read_text())
    assert r["policy_overrides"] == {"n_action_steps": 2} and r["pc_success"] == 0.0
    assert [e["seed"] for e in r["per_episode"]] == [100000, 100001]
    for e in r["per_episode"]:
        assert len(e["xy_mm"]) == len(e["height_mm"]) == len(e["slip_trace_mm"]) == 10 and e["end"] in CLASSES[1:]
        assert e["height_mm"][-1] > 20.0  # ten steps from the start pose: the holes are far above the tips
    assert sum(r["summary"]["counts"].values()) == 2
    rows = [line for line in report_insertion.failures_table(tmp_path) if line.startswith("| quick |")]
    assert len(rows) == 1 and "n_action_steps=2" in rows[0]


def test_heldout_loss_scores_every_checkpoint_on_fresh_demonstrations(bench, tmp_path):
    sys.path.insert(0, str(BENCH))
    import insertion_heldout_loss as hl
    import report_insertion

    argv = ["--run", str(bench["tcfmp_p2"]), "--heldout-episodes", "2", "--windows", "16", "--batch-size", "8",
            "--data-root", str(tmp_path / "data"), "--out", str(tmp_path)]  # fmt: skip
    assert hl.main(argv) == 0
    (path,) = (tmp_path / "insertion" / "heldout_loss").glob("*.json")
    r = json.loads(path.read_text())
    assert r["heldout_start_seed"] == 200000 and r["heldout_episodes"] == 2
    assert [p["step"] for p in r["points"]] == [2, 4]
    for p in r["points"]:
        assert p["train_loss"] > 0 and p["heldout_loss"] > 0 and p["windows_each"] == 16
    assert (tmp_path / "data" / "insertion_low" / "heldout_200000" / "meta" / "info.json").is_file()
    rows = [line for line in report_insertion.heldout_loss_table(tmp_path) if "| 0 | low |" in line]
    assert len(rows) == 2
    with pytest.raises(SystemExit, match="overlaps the demonstrations"):
        hl.main([*argv, "--heldout-start-seed", "0"])


def test_chunk_error_scores_every_checkpoint_against_its_demonstrations(bench, tmp_path):
    sys.path.insert(0, str(BENCH))
    import insertion_chunk_error as ce
    import report_insertion

    for method in ("tcfmp_p2", "diffusion"):
        argv = ["--run", str(bench[method]), "--windows", "8", "--batch-size", "4", "--out", str(tmp_path)]
        assert ce.main(argv) == 0
    files = sorted((tmp_path / "insertion" / "chunk_error").glob("*.json"))
    assert [json.loads(f.read_text())["method"] for f in files] == ["diffusion", "tcfmp_p2"]
    for f in files:
        r = json.loads(f.read_text())
        assert [p["step"] for p in r["points"]] == [2, 4]
        for p in r["points"]:
            assert p["windows"] == 8 and p["mse"] > 0 and p["mse_predict_zero"] > 0 and len(p["mse_per_dim"]) == 18
            assert p["mse_predict_mean"] > 0 and p["scored_actions"].startswith("1..")
    rows = [line for line in report_insertion.chunk_error_table(tmp_path) if "| low | 0 |" in line]
    assert len(rows) == 4


def test_dagger_round_labels_rollouts_and_the_runner_trains_on_them(bench, tmp_path):
    """insertion_dagger.py rolls a quick checkpoint out, merges the labelled frames after the demonstrations;
    insertion_comparison.py --train-data trains FMP on the merged set and records it."""
    model = json.loads(bench["tcfmp_p2"].read_text())["checkpoints"][-1]["path"]
    demos = next(bench["data"].glob("insertion_low*/base"))
    merged, summary = tmp_path / "dagger" / "data", tmp_path / "dagger.json"
    dagger = [sys.executable, str(BENCH / "insertion_dagger.py"), "--checkpoint", model, "--demos", str(demos),
              "--noise", "low", "--root", str(merged), "--summary", str(summary), "--episodes", "2",
              "--max-steps", "6", "--batch-size", "2"]  # fmt: skip
    _run(dagger)
    s = json.loads(summary.read_text())
    assert s["demo_episodes"] == 3 and s["merged_episodes"] == 5 and s["labelled_lengths"] == [6, 6]
    assert s["merged_frames"] == json.loads((demos / "meta/info.json").read_text())["total_frames"] + 12
    assert s["rollout_start_seed"] == 300000
    sys.path.insert(0, str(BENCH))
    import report_insertion

    (tmp_path / "res" / "insertion" / "dagger").mkdir(parents=True)
    (tmp_path / "res" / "insertion" / "dagger" / "r1.json").write_text(summary.read_text())
    rows = [line for line in report_insertion.dagger_table(tmp_path / "res") if line.startswith("| r1 |")]
    assert len(rows) == 1 and "| 2 (300000...) | 0 | 12 | 5, " in rows[0], rows
    _run(dagger)  # resumable: both outputs exist, nothing to do
    clash = [sys.executable, str(BENCH / "insertion_dagger.py"), "--checkpoint", model, "--demos", str(demos),
             "--noise", "low", "--root", str(tmp_path / "other"), "--summary", str(tmp_path / "other.json"),
             "--start-seed", "100010"]  # fmt: skip
    proc = run_script(clash, timeout=120)
    assert proc.returncode != 0 and "evaluation seeds" in proc.stderr and not (tmp_path / "other").exists()
    out = tmp_path / "results"
    _run([sys.executable, str(BENCH / "insertion_comparison.py"), "--method", "fmp", "--noise", "low", "--seed", "0",
          "--quick", "--out", str(out), "--data-root", str(bench["data"]), "--work-dir", str(tmp_path / "work"),
          "--train-data", str(merged)])  # fmt: skip
    r = json.loads(next((out / "insertion" / "low" / "fmp").glob("*.json")).read_text())
    assert r["data"]["variant"] == "train_data" and r["data"]["train_data"]["episodes"] == 5
    trained_on = json.loads((Path(r["checkpoints"][0]["path"]) / "train_config.json").read_text())["dataset"]["root"]
    assert Path(trained_on) == merged.resolve()


def test_demonstrations_of_an_older_format_are_recorded_again(tmp_path):
    sys.path.insert(0, str(BENCH))
    import insertion_comparison

    from lerobot_tcfmp.data.insertion_demos import DEMO_FORMAT

    old = tmp_path / "insertion_low_2ep"
    (old / "base").mkdir(parents=True)
    (old / "generation.json").write_text(json.dumps({"seeds": [0, 1], "kept": 2}))  # no "format": raw actions
    data = insertion_comparison.ensure_datasets(tmp_path, "low", 2)
    assert data["record"]["format"] == DEMO_FORMAT and data["record"]["kept"] == 2
    assert json.loads((old / "generation.json").read_text())["format"] == DEMO_FORMAT
    assert (data["roots"]["p3"] / "meta" / "info.json").is_file()


def test_dagger_recipe_seeds_are_disjoint_across_rounds_and_training_seeds():
    sys.path.insert(0, str(BENCH))
    import insertion_dagger_recipe as recipe

    assert recipe.rollout_start_seed(0, 1) == 300000 and recipe.rollout_start_seed(0, 2) == 301000
    starts = [recipe.rollout_start_seed(s, k) for s in range(3) for k in range(1, 11)]
    spans = sorted((a, a + recipe.ROUND_STRIDE) for a in starts)
    assert all(hi <= lo for (_, hi), (lo, _) in zip(spans, spans[1:], strict=False))
    with pytest.raises(ValueError, match="rounds are 1..10"):
        recipe.rollout_start_seed(0, 11)


def test_dagger_recipe_default_flags_are_insertion_comparison_flags():
    """The recipe's default flags reach insertion_comparison.py unchanged: they must parse there, as the recipe
    the docs describe (EMA 0.999, 8000 steps, 2 checkpoints, H 16 / 24 / 4, temperature 0, the episode clock)."""
    sys.path.insert(0, str(BENCH))
    import insertion_comparison
    import insertion_dagger_recipe as recipe

    args, rest = recipe.build_parser().parse_known_args(["--noise", "low", "--seed", "0"])
    assert rest == [] and args.rounds == 2 and args.rollout_step == "last"
    common = ["--method", recipe.METHOD, "--noise", "low", "--seed", "0"]
    parsed = insertion_comparison.build_parser().parse_args([*common, *recipe.DEFAULT_RECIPE])
    assert (parsed.ema_decay, parsed.steps, parsed.checkpoints) == (0.999, 8000, 2)
    assert parsed.horizons == [16, 24, 4] and parsed.noise_temperature == 0.0 and parsed.episode_clock


def test_dagger_recipe_runs_its_rounds_and_resumes(bench, tmp_path):
    """Round 0 on the demonstrations, round 1 on them plus the expert's labels of round 0's rollouts, each round's
    checkpoints evaluated on validation seeds and the best one rolled out, then round 1's best on the test seeds;
    a second call finds every round done and trains nothing."""
    from lerobot_tcfmp.benchmarking.checkpoint_selection import select_checkpoint
    from lerobot_tcfmp.benchmarking.insertion_failures import summarize

    out, work = tmp_path / "results", tmp_path / "work"
    cmd = [sys.executable, str(BENCH / "insertion_dagger_recipe.py"), "--noise", "low", "--seed", "0", "--rounds", "1",
           "--name", "quick", "--rollout-step", "best", "--rollout-episodes", "2", "--rollout-max-steps", "6",
           "--rollout-batch-size", "2", "--final-episodes", "2", "--data-root", str(bench["data"]), "--out", str(out),
           "--quick", "--work-dir", str(work), "--horizons", "2", "8", "4"]  # fmt: skip
    # 'best' chooses by the rounds' own evaluation: refused before any training unless that is on validation seeds.
    refused = run_script(cmd, timeout=120)
    assert refused.returncode != 0 and "--eval-start-seed 200000" in refused.stderr, refused.stderr[-2000:]
    assert not (out / "recipe_insertion").exists()
    cmd += ["--eval-start-seed", "200000"]
    _run(cmd)
    runs = {
        k: list((out / "recipe_insertion" / f"dagger{k}_quick" / "insertion/low/tcfmp_p1").glob("*.json"))
        for k in (0, 1)
    }
    assert all(len(v) == 1 for v in runs.values()), runs
    r0, r1 = (json.loads(runs[k][0].read_text()) for k in (0, 1))
    assert r0["data"]["train_data"] is None and r0["horizons"]["n_obs_steps"] == 2
    assert r0["eval"]["seeds"] == r1["eval"]["seeds"] == [200000, 200001]  # validation seeds, not the test seeds
    summary = json.loads((out / "insertion/dagger/quick_seed0_r1.json").read_text())
    assert summary["rollout_start_seed"] == 300000 and summary["labelled_lengths"] == [6, 6]
    assert summary["checkpoint"] == select_checkpoint(r0, "best")["path"]
    assert r1["data"]["train_data"]["episodes"] == summary["merged_episodes"] == 5
    final = json.loads((out / "insertion/failures/dagger1_quick_seed0_final.json").read_text())
    assert final["checkpoint"] == select_checkpoint(r1, "best")["path"] and final["start_seed"] == 100000
    assert summarize(final["per_episode"])["episodes"] == 2
    proc = run_script(cmd, timeout=300)
    assert proc.returncode == 0 and proc.stderr.count("skipped") == 3 and "training" not in proc.stderr, proc.stderr
    assert [len(list(p.parent.glob("*.json"))) for p in (runs[0][0], runs[1][0])] == [1, 1]
