"""The main-job section (`benchmarks/report_main_job.py`): the recipe shown is the committed config's, its table
names its evaluation seeds, and the README's headline row is its mean ± std over training seeds."""

import json

import report_main_job
from report_sections import Context


def _main_job_run(recipe: str, seed: int, steps: int, command: str = "bash examples/pusht_main.sh") -> dict:
    policy = {"down_dims": [64, 128, 256], "optimizer_lr": 0.0014, "solver": "euler", "num_inference_steps": 10}
    policy |= {"guidance_scale": 5.0, "n_action_steps": 8, "use_ema": False}
    return {
        "recipe": recipe,
        "seed": seed,
        "command": command,
        "policy_config": policy,
        "train_config": {"steps": steps, "batch_size": 128},
    }


def test_the_default_recipe_is_the_config_match_with_most_seeds_and_the_demonstrations(tmp_path):
    config = tmp_path / "config.json"
    policy = _main_job_run("x", 0, 10000)["policy_config"]
    config.write_text(json.dumps({"policy": policy, "steps": 10000, "batch_size": 128}))
    by_recipe = {
        "config": [_main_job_run("config", 0, 10000)],
        "fbc": [_main_job_run("fbc", s, 10000, "TRAIN_FLAGS='--dataset.root=/x' bash ...") for s in range(4)],
        "steps20k": [_main_job_run("steps20k", s, 20000) for s in range(5)],
        "w64_b128": [_main_job_run("w64_b128", s, 10000) for s in range(3)],
    }
    assert report_main_job.default_recipe(by_recipe, config) == "w64_b128"
    # A variant with as many seeds, its policy field set by a flag the config does not hold, is not the main job;
    # flags that restate the config's own values are.
    by_recipe["para"] = [
        _main_job_run("para", s, 10000, "TRAIN_FLAGS='--policy.instruction_paraphrases=/x/pusht.json' bash ...")
        for s in range(3)
    ]
    assert report_main_job.default_recipe(by_recipe, config) == "w64_b128"
    restated = "TRAIN_FLAGS='--policy.down_dims=[64,128,256] --policy.optimizer_lr=1.4e-3 --steps=10000' bash ..."
    assert report_main_job.policy_flags_off_config(restated, policy) == []
    assert report_main_job.policy_flags_off_config("--policy.down_dims=[1,2]", policy) == ["--policy.down_dims=[1,2]"]
    del by_recipe["para"], by_recipe["w64_b128"]
    assert report_main_job.default_recipe(by_recipe, config) == "config"
    assert report_main_job.default_recipe({"fbc": by_recipe["fbc"]}, config) is None


def test_only_the_default_recipe_is_tabulated_and_the_headline_is_its_mean(tmp_path):
    from lerobot_tcfmp.benchmarking.pusht import MODE_CONFIGS

    cfg = json.loads(MODE_CONFIGS["state"].read_text())
    policy = {**cfg["policy"], "scheduler_warmup_steps": 500, "instruction": "Push the T."}
    for recipe, seed, success, steps in (("default", 0, 70.0, cfg["steps"]), ("default", 1, 80.0, cfg["steps"]),
                                         ("longer", 0, 99.0, 3 * cfg["steps"])):  # fmt: skip
        run = _main_job_run(recipe, seed, steps) | {"policy_config": policy, "pc_success": success}
        run |= {"avg_max_reward": success / 100, "n_episodes": 100, "eval_start_seed": 100000, "eval_ep_s": 1.0}
        run["train_config"] = {"steps": steps, "batch_size": cfg["batch_size"]}
        path = tmp_path / "recipe" / "main_job" / recipe / f"seed{seed}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(run))
    ctx = Context(tmp_path, tmp_path / "BENCHMARKS.md")
    text = "\n".join(report_main_job.main_job_section(ctx))
    assert "| 0 | 70.0 | 0.700 |" in text and "| 1 | 80.0 | 0.800 |" in text and "99.0" not in text
    assert "| **mean ± std**, 2 seeds | 75.0 ± 7.1 | 0.750 ± 0.071 |" in text
    assert "env seeds 100000-100099 (test range)" in text and "The 1 other recipes" in text
    assert len(ctx.used) == 2
    (row,) = report_main_job.main_job_headline(ctx)
    assert row.result == "75.0 ± 7.1 % success, avg max reward 0.750 ± 0.071 (2 training seeds)"
    assert row.command == "SEED=S bash examples/pusht_main.sh" and row.heading == "PushT main job (state, CPU)"
