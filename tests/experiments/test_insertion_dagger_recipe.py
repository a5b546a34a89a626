"""The insertion DAgger recipe (experiments/insertion_dagger.py, insertion_dagger_recipe.py) end to end at the
comparison's `--quick` budget, on the quick insertion runs of `tests/conftest.py`."""

import json
import sys
from pathlib import Path

import pytest
from benchmark_helpers import BENCH, REPO_ROOT, run_checked as _run, run_script

EXPERIMENTS = REPO_ROOT / "experiments"


def test_dagger_round_labels_rollouts_and_the_runner_trains_on_them(insertion_bench, tmp_path):
    """insertion_dagger.py rolls a quick checkpoint out, merges the labelled frames after the demonstrations;
    insertion_comparison.py --train-data trains FMP on the merged set and records it."""
    model = json.loads(insertion_bench["tcfmp_p2"].read_text())["checkpoints"][-1]["path"]
    demos = next(insertion_bench["data"].glob("insertion_low*/base"))
    merged, summary = tmp_path / "dagger" / "data", tmp_path / "dagger.json"
    dagger = [sys.executable, str(EXPERIMENTS / "insertion_dagger.py"), "--checkpoint", model, "--demos", str(demos),
              "--noise", "low", "--root", str(merged), "--summary", str(summary), "--episodes", "2",
              "--max-steps", "6", "--batch-size", "2"]  # fmt: skip
    _run(dagger)
    s = json.loads(summary.read_text())
    assert s["demo_episodes"] == 3 and s["merged_episodes"] == 5 and s["labelled_lengths"] == [6, 6]
    assert s["merged_frames"] == json.loads((demos / "meta/info.json").read_text())["total_frames"] + 12
    assert s["rollout_start_seed"] == 300000
    _run(dagger)  # resumable: both outputs exist, nothing to do
    clash = [sys.executable, str(EXPERIMENTS / "insertion_dagger.py"), "--checkpoint", model, "--demos", str(demos),
             "--noise", "low", "--root", str(tmp_path / "other"), "--summary", str(tmp_path / "other.json"),
             "--start-seed", "100010"]  # fmt: skip
    proc = run_script(clash, timeout=120)
    assert proc.returncode != 0 and "evaluation seeds" in proc.stderr and not (tmp_path / "other").exists()
    out = tmp_path / "results"
    _run([sys.executable, str(BENCH / "insertion_comparison.py"), "--method", "fmp", "--noise", "low", "--seed", "0",
          "--quick", "--out", str(out), "--data-root", str(insertion_bench["data"]),
          "--work-dir", str(tmp_path / "work"), "--train-data", str(merged)])  # fmt: skip
    r = json.loads(next((out / "insertion" / "low" / "fmp").glob("*.json")).read_text())
    assert r["data"]["variant"] == "train_data" and r["data"]["train_data"]["episodes"] == 5
    trained_on = json.loads((Path(r["checkpoints"][0]["path"]) / "train_config.json").read_text())["dataset"]["root"]
    assert Path(trained_on) == merged.resolve()


def test_dagger_recipe_seeds_are_disjoint_across_rounds_and_training_seeds():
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
    import insertion_comparison
    import insertion_dagger_recipe as recipe

    args, rest = recipe.build_parser().parse_known_args(["--noise", "low", "--seed", "0"])
    assert rest == [] and args.rounds == 2 and args.rollout_step == "last"
    common = ["--method", recipe.METHOD, "--noise", "low", "--seed", "0"]
    parsed = insertion_comparison.build_parser().parse_args([*common, *recipe.DEFAULT_RECIPE])
    assert (parsed.ema_decay, parsed.steps, parsed.checkpoints) == (0.999, 8000, 2)
    assert parsed.horizons == [16, 24, 4] and parsed.noise_temperature == 0.0 and parsed.episode_clock


def test_dagger_recipe_runs_its_rounds_and_resumes(insertion_bench, tmp_path):
    """Round 0 on the demonstrations, round 1 on them plus the expert's labels of round 0's rollouts, each round's
    checkpoints evaluated on validation seeds and the best one rolled out, then round 1's best on the test seeds;
    a second call finds every round done and trains nothing."""
    from checkpoint_selection import select_checkpoint
    from insertion_failures import summarize

    out, work = tmp_path / "results", tmp_path / "work"
    cmd = [sys.executable, str(EXPERIMENTS / "insertion_dagger_recipe.py"), "--noise", "low", "--seed", "0",
           "--rounds", "1", "--name", "quick", "--rollout-step", "best", "--rollout-episodes", "2",
           "--rollout-max-steps", "6", "--rollout-batch-size", "2", "--final-episodes", "2",
           "--data-root", str(insertion_bench["data"]), "--out", str(out), "--quick",
           "--work-dir", str(work), "--horizons", "2", "8", "4"]  # fmt: skip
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
