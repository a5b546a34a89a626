"""The PushT recipe report's sampler tables: entries evaluated at another initial-noise temperature go to
their own table and never into the sampler cells of the saved temperature."""

import sys

from benchmark_helpers import BENCH


def _sweep(seed: int, start: int, entries: dict[str, tuple[float | None, float]]) -> dict:
    def entry(temperature, success):
        e = {
            "solver": "euler",
            "steps": 10,
            "guidance_scale": 5.0,
            "velocity_evaluations": 10,
            "pc_success": success,
            "avg_max_reward": success / 100,
        }
        return e if temperature is None else {**e, "noise_temperature": temperature}

    return {
        "train_seed": seed,
        "start_seed": start,
        "episodes": 100,
        "policy_config": {"n_action_steps": 8, "noise_temperature": 1.0},
        "entries": {k: entry(t, s) for k, (t, s) in entries.items()},
    }


def test_temperature_entries_have_their_own_table():
    sys.path.insert(0, str(BENCH))
    import report_recipe

    sweeps = [
        _sweep(0, 200000, {"euler-10-w5-t1": (1.0, 60.0), "euler-10-w5-t0": (0.0, 80.0)}),
        _sweep(1, 200000, {"euler-10-w5-t1": (1.0, 70.0), "euler-10-w5-t0": (0.0, 90.0)}),
    ]
    cells = report_recipe.sampler_cells(sweeps)
    assert [e["pc_success"] for e in cells[("euler", 10, 5.0)]] == [60.0, 70.0]  # the saved T = 1 only
    rows = [line for line in report_recipe.temperature_section("drop0", sweeps) if line.startswith("| 200000")]
    assert rows == [
        "| 200000 | Euler | 10 | 5 | 1 (saved) | 65.0 ± 7.1 | 0.650 ± 0.071 | 2 |",
        "| 200000 | Euler | 10 | 5 | 0 | 85.0 ± 7.1 | 0.850 ± 0.071 | 2 |",
    ]
    assert report_recipe.temperature_section("drop0", [_sweep(0, 100000, {"euler-10-w5": (None, 50.0)})]) == []


def test_time_to_success_table_has_a_row_per_seed_and_the_mean():
    sys.path.insert(0, str(BENCH))
    from report_recipe import time_to_success_section

    def run(seed, within300, median):
        return {
            "recipe": "drop0",
            "seed": seed,
            "label": "",
            "episode_length": 1000,
            "standard_episode_length": 300,
            "start_seed": 100000,
            "pc_success_within": {"300": within300, "1000": 100.0},
            "success_step_median": median,
            "reward_milestones": {"0.5": {"step_median": 50}, "0.9": {"step_median": median - 60}},
            "lead_mean": 20.0,
            "speed_mean": 8.0,
            "demos": {
                "episodes": 206,
                "length_median": 122,
                "length_p90": 168,
                "length_max": 246,
                "lead_mean": 23.3,
                "speed_mean": 9.46,
                "reward_milestones": {
                    "0.5": {"step_median": 30, "pc_reached": 100.0},
                    "0.9": {"step_median": None, "pc_reached": 0.0},
                    "success": {"step_median": None, "pc_reached": 0.0},
                },
            },
        }

    lines = time_to_success_section([run(0, 80.0, 200), run(1, 70.0, 220)])
    text = "\n".join(lines)
    assert "| drop0 | 0 | 80 | 100 | 50 / 140 / 200 | 20.0 | 8.00 |" in text
    assert "| **drop0**, mean ± std | 2 seeds | 75 ± 7 | 100 ± 0 | 50 ± 0 / 150 ± 14 / 210 ± 14 |" in text
    assert (
        "median length 122 steps" in text
        and "0.9 in 100 / 0 % of the episodes, at median frame 30 / -, and the success coverage in 0 %" in text
        and time_to_success_section([]) == []
    )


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
    import json

    sys.path.insert(0, str(BENCH))
    import report_recipe

    config = tmp_path / "config.json"
    policy = _main_job_run("x", 0, 10000)["policy_config"]
    config.write_text(json.dumps({"policy": policy, "steps": 10000, "batch_size": 128}))
    by_recipe = {
        "config": [_main_job_run("config", 0, 10000)],
        "fbc": [_main_job_run("fbc", s, 10000, "TRAIN_FLAGS='--dataset.root=/x' bash ...") for s in range(4)],
        "steps20k": [_main_job_run("steps20k", s, 20000) for s in range(5)],
        "w64_b128": [_main_job_run("w64_b128", s, 10000) for s in range(3)],
    }
    assert report_recipe.default_recipe(by_recipe, config) == "w64_b128"
    del by_recipe["w64_b128"]
    assert report_recipe.default_recipe(by_recipe, config) == "config"
    assert report_recipe.default_recipe({"fbc": by_recipe["fbc"]}, config) is None
