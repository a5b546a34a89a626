"""Table II's report (`benchmarks/report_insertion.py`): only runs at the config's budget enter the table; runs at
other budgets are listed apart, never averaged with it; Diffusion Policy's row names its sampler."""

import json
import sys

from benchmark_helpers import BENCH

sys.path.insert(0, str(BENCH))
import report_insertion  # noqa: E402

BUDGET = report_insertion.table_budget()
SEEDS = [100000, 100001]


def _run(method: str, seed: int, steps: int, horizons: tuple[int, int, int], success: list[float], **extra) -> dict:
    checkpoints = [
        {"step": steps * (i + 1) // len(success), "pc_success": s, "avg_sum_reward": s - 50.0,
         "sum_rewards": [s - 50.0, s - 50.0], "seeds": SEEDS, "n_episodes": 2, "eval_ep_s": 1.0}
        for i, s in enumerate(success)
    ]  # fmt: skip
    return {
        "method": method, "seed": seed, "noise": "low", "steps": steps, "complete": True, "quick": False,
        "horizons": dict(zip(("n_obs_steps", "horizon", "n_action_steps"), horizons, strict=True)),
        "eval": {"max_episode_steps": 300}, "checkpoints": checkpoints, **extra,
    }  # fmt: skip


def _write(root, run: dict, name: str) -> None:
    path = root / "insertion" / run["noise"] / run["method"] / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(run))


def test_the_config_budget_is_the_insertion_configs_steps_and_horizons():
    cfg = json.loads(report_insertion.TASK_CONFIG.read_text())
    policy = cfg["policy"]
    assert BUDGET == (cfg["steps"], policy["n_obs_steps"], policy["horizon"], policy["n_action_steps"])


def test_runs_at_another_budget_stay_out_of_table_two(tmp_path):
    steps, *h = BUDGET
    _write(tmp_path, _run("sfp", 0, steps, tuple(h), [10.0, 30.0]), "seed0_new")
    _write(tmp_path, _run("sfp", 0, 20000, (4, 16, 8), [90.0, 90.0]), "seed0_old")
    _write(tmp_path, _run("diffusion", 0, steps, tuple(h), [0.0, 20.0], diffusion_inference_steps=10), "seed0")
    table, other = report_insertion.split_by_budget(report_insertion.load_runs(tmp_path, False), BUDGET)
    assert [r["steps"] for r in table["low"]["sfp"]] == [steps] and [r["steps"] for r in other["low"]["sfp"]] == [20000]
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    main = text.split("### Noise high")[0]
    # The table's SFP row holds only the run at the config's budget (best 30 %, not the other budget's 90 %).
    sfp_row = next(line for line in main.splitlines() if line.startswith("| Streaming Flow Policy |"))
    assert f"| 1 (0) | {steps} |" in sfp_row and "| 30.0 (1 seed) |" in sfp_row and "90.0" not in sfp_row
    assert "| Diffusion Policy (LeRobot `diffusion`), DDIM-10 | 1 (0) |" in main
    other_part = text.split("### Runs at other budgets (not in Table II)")[1]
    assert "| low | Streaming Flow Policy | 20000 | 4 / 16 / 8 | 1 (0) | 2 x 2 | 90.0 (1 seed) |" in other_part


def _flow(seed: int, temperature: float, ema: float | None) -> dict:
    steps, *h = BUDGET
    cfg = {"use_ema": ema is not None, "ema_decay": ema or 0.999, "noise_temperature": temperature}
    return _run("fmp", seed, steps, tuple(h), [50.0], noise_temperature=temperature, policy_config=cfg)


def test_a_flow_run_enters_table_two_only_with_the_configs_sampler(tmp_path):
    policy = json.loads(report_insertion.TASK_CONFIG.read_text())["policy"]
    ema = policy["ema_decay"] if policy["use_ema"] else None
    _write(tmp_path, _flow(1, policy["noise_temperature"], ema), "seed1")
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    assert "Runs at other budgets" not in text and "| Flow Matching Policy (FMP) | 1 (1) |" in text
    _write(tmp_path, _flow(2, policy["noise_temperature"] + 1.0, ema), "seed2")  # a probe's temperature
    table, other = report_insertion.split_by_budget(report_insertion.load_runs(tmp_path, False), BUDGET)
    assert [r["seed"] for r in table["low"]["fmp"]] == [1] and [r["seed"] for r in other["low"]["fmp"]] == [2]
    assert report_insertion.method_label("diffusion", [{"diffusion_inference_steps": None}]).endswith(", DDPM-100")


def test_diffusion_label_names_its_sampler():
    assert report_insertion.method_label("diffusion", [{"diffusion_inference_steps": None}]).endswith(", DDPM-100")
    assert report_insertion.method_label("sfp", [{}]) == "Streaming Flow Policy"
