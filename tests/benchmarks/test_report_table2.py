"""Table II's protocol (`benchmarks/comparison_protocol.py`) and report (`benchmarks/report_insertion.py`): only runs
with the protocol's settings enter the table; other runs are counted apart, never averaged with it; Diffusion
Policy's row names its sampler; the paper's numbers sit beside ours; the DAgger recipe is reported apart, with its
privileged expert named."""

import json

import comparison_protocol
import report_insertion
from report_sections import Context

CONFIG = comparison_protocol.load_config()
POLICY = CONFIG["policy"]
STEPS = int(CONFIG["steps"])
H = tuple(POLICY[k] for k in comparison_protocol.HORIZON_KEYS)
LR = POLICY["optimizer_lr"]
SEEDS = [100000, 100001]
EVALUATION, DEMOS = comparison_protocol.TABLE_EVALUATION, comparison_protocol.TABLE_DEMOS
SAMPLER_KEYS = ("use_ema", "ema_decay", "noise_temperature", "guidance_scale", "solver", "num_inference_steps")


def _run(method: str, seed: int, steps: int, horizons: tuple[int, int, int], success: list[float], **extra) -> dict:
    checkpoints = [
        {"step": steps * (i + 1) // len(success), "pc_success": s, "avg_sum_reward": s - 50.0,
         "sum_rewards": [s - 50.0, s - 50.0], "seeds": SEEDS, "n_episodes": 2, "eval_ep_s": 1.0}
        for i, s in enumerate(success)
    ]  # fmt: skip
    run = {
        "method": method, "task": "insertion", "seed": seed, "noise": "low", "steps": steps, "complete": True,
        "quick": False,
        "horizons": dict(zip(comparison_protocol.HORIZON_KEYS, horizons, strict=True)),
        "n_checkpoints": EVALUATION["checkpoints"],
        "eval": {"max_episode_steps": EVALUATION["max_episode_steps"], "start_seed": SEEDS[0],
                 "episodes_per_checkpoint": EVALUATION["episodes"]},
        "checkpoints": checkpoints, "train_wall_s": 1800.0, "eval_wall_s": 1800.0,
        "optimizer": {"lr": LR}, "batch_size": CONFIG["batch_size"], "down_dims": POLICY["down_dims"],
        "episode_clock_fps": None,
        "data": {"train_data": None, "episodes": DEMOS["episodes"], "generation": {"format": DEMOS["format"]}},
    }  # fmt: skip
    if method == "sfp":  # its first chunk from the dataset's mean action
        run["policy_config"] = {"start_from_state": False, "start_action": [0.5] * 18}
    if method == "diffusion":
        run["diffusion_inference_steps"] = comparison_protocol.TABLE_DIFFUSION_STEPS
        run["policy_config"] = {"normalization_mapping": {"STATE": "MIN_MAX", "ENV": "MIN_MAX", "ACTION": "MIN_MAX"}}
    return {**run, **extra}


def _write(root, run: dict, name: str) -> None:
    path = root / "insertion" / run["noise"] / run["method"] / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(run))


def _split(root):
    return report_insertion.split_by_protocol(report_insertion.load_runs(root, False), CONFIG)


def test_the_protocol_is_the_insertion_configs_budget_for_every_method():
    for method in ("tcfmp_p1", "fmp", "sfp", "diffusion"):
        key = comparison_protocol.table_key(method, CONFIG, "insertion")
        assert key["steps"] == STEPS and tuple(key["horizons"].values()) == H
        assert key["lr"] == comparison_protocol.table_lr(method, CONFIG)
    dp = comparison_protocol.table_key("diffusion", CONFIG, "insertion")
    assert dp["sampler"] == ("diffusion", comparison_protocol.TABLE_DIFFUSION_STEPS)
    assert dp["environment_state"] == "MIN_MAX"


def test_runs_with_other_settings_stay_out_of_table_two(tmp_path):
    _write(tmp_path, _run("sfp", 0, STEPS, H, [10.0, 30.0]), "seed0_new")
    _write(tmp_path, _run("sfp", 0, 20000, (4, 16, 8), [90.0, 90.0]), "seed0_old")
    _write(tmp_path, _run("sfp", 1, STEPS, H, [70.0, 70.0], optimizer={"lr": LR / 10}), "seed1_other_lr")
    start0 = _run("sfp", 2, STEPS, H, [60.0, 60.0], policy_config={"start_from_state": False})  # before start_action
    _write(tmp_path, start0, "seed2_start0")
    _write(tmp_path, _run("diffusion", 0, STEPS, H, [0.0, 20.0]), "seed0")
    raw = _run("diffusion", 1, STEPS, H, [60.0, 60.0], policy_config={"normalization_mapping": {"STATE": "MIN_MAX"}})
    _write(tmp_path, raw, "seed1_raw_env")
    table, other = _split(tmp_path)
    assert [r["steps"] for r in table["low"]["sfp"]] == [STEPS]
    assert sorted(r["seed"] for r in other["low"]["sfp"]) == [0, 1, 2]
    assert [r["seed"] for r in table["low"]["diffusion"]] == [0] and [r["seed"] for r in other["low"]["diffusion"]] == [
        1
    ]
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    main = text.split("### Noise high")[0]
    # The table's SFP row holds only the run with the protocol's settings (best 30 %, not 90 or 70 %).
    sfp_row = next(line for line in main.splitlines() if line.startswith("| Streaming Flow Policy |"))
    assert f"| 1 (0) | {STEPS} |" in sfp_row and "| 30.0 (1 seed) |" in sfp_row and "90.0" not in sfp_row
    assert "| Diffusion Policy (LeRobot `diffusion`), DDIM-10 | 1 (0) |" in main
    line = next(line for line in text.splitlines() if line.startswith("Not in Table II"))
    assert "1 Diffusion Policy (LeRobot `diffusion`) at noise low, 3 Streaming Flow Policy at noise low." in line


def _flow(seed: int, temperature: float, ema: float | None) -> dict:
    cfg = {"use_ema": ema is not None, "ema_decay": ema or 0.999, "noise_temperature": temperature}
    cfg |= {"solver": POLICY["solver"], "num_inference_steps": POLICY["num_inference_steps"]}
    return _run("fmp", seed, STEPS, H, [50.0], noise_temperature=temperature, policy_config=cfg)


def test_a_flow_run_enters_table_two_only_with_the_configs_sampler(tmp_path):
    ema = POLICY["ema_decay"] if POLICY["use_ema"] else None
    _write(tmp_path, _flow(1, POLICY["noise_temperature"], ema), "seed1")
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    assert "Runs with other settings" not in text and "| Flow Matching Policy (FMP) | 1 (1) |" in text
    _write(tmp_path, _flow(2, POLICY["noise_temperature"] + 1.0, ema), "seed2")  # a probe's temperature
    table, other = _split(tmp_path)
    assert [r["seed"] for r in table["low"]["fmp"]] == [1] and [r["seed"] for r in other["low"]["fmp"]] == [2]


def test_the_papers_setting_only(tmp_path):
    from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED

    assert comparison_protocol.EVAL_START_SEED == EVAL_START_SEED
    _write(tmp_path, _flow(0, POLICY["noise_temperature"], POLICY["ema_decay"]), "seed0")
    clocked = dict(_flow(1, POLICY["noise_temperature"], POLICY["ema_decay"]), episode_clock_fps=50)
    dagger = dict(_flow(2, POLICY["noise_temperature"], POLICY["ema_decay"]), data={"train_data": {"root": "/x"}})
    other_seeds = _flow(3, POLICY["noise_temperature"], POLICY["ema_decay"])
    other_seeds["eval"] = {**other_seeds["eval"], "start_seed": 200000}
    for run in (clocked, dagger, other_seeds):
        _write(tmp_path, run, f"seed{run['seed']}")
    table, other = _split(tmp_path)
    assert [r["seed"] for r in table["low"]["fmp"]] == [0]
    assert sorted(r["seed"] for r in other["low"]["fmp"]) == [1, 2, 3]


def test_the_sweeps_check_names_what_differs(tmp_path, capsys):
    good, other_lr = tmp_path / "good.json", tmp_path / "other_lr.json"
    good.write_text(json.dumps(_run("sfp", 0, STEPS, H, [10.0] * 5)))
    other_lr.write_text(json.dumps(_run("sfp", 0, STEPS, H, [10.0] * 5, optimizer={"lr": 1e-4})))
    assert comparison_protocol.main([str(good), "--checkpoints", "5"]) == 0
    assert comparison_protocol.main([str(good), "--checkpoints", "4"]) == 1
    assert comparison_protocol.main([str(other_lr)]) == 1
    assert "lr: 0.0001, protocol" in capsys.readouterr().err


def test_diffusion_label_names_its_sampler():
    assert report_insertion.method_label("diffusion", [{"diffusion_inference_steps": None}]).endswith(", DDPM-100")
    assert report_insertion.method_label("sfp", [{}]) == "Streaming Flow Policy"


def _protocol_flow(method: str, seed: int, success: list[float], **extra) -> dict:
    """A TC-FMP / FMP run with the protocol's sampler settings."""
    cfg = {key: POLICY[key] for key in SAMPLER_KEYS}
    return _run(
        method, seed, STEPS, H, success, noise_temperature=POLICY["noise_temperature"], policy_config=cfg, **extra
    )


def test_a_rerun_of_a_seed_counts_once(tmp_path):
    _write(tmp_path, _protocol_flow("fmp", 0, [10.0], created_utc="20261201T000000Z"), "seed0_old")
    _write(tmp_path, _protocol_flow("fmp", 0, [30.0], created_utc="20261202T000000Z"), "seed0_new")
    _write(tmp_path, _protocol_flow("fmp", 1, [50.0], created_utc="20261201T000000Z"), "seed1")
    table, other = _split(tmp_path)
    assert sorted((r["seed"], r["checkpoints"][0]["pc_success"]) for r in table["low"]["fmp"]) == [(0, 30.0), (1, 50.0)]
    assert [r["checkpoints"][0]["pc_success"] for r in other["low"]["fmp"]] == [10.0]
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    assert "| Flow Matching Policy (FMP) | 2 (0, 1) |" in text and "| 40.0 ± 14.1 (30.0-50.0) |" in text
    assert "older reruns of a seed: 1 Flow Matching Policy (FMP) at noise low." in text
    assert (
        "Compute: the 2 runs in Table II took 2.0 h of wall time (1.0 h training, 1.0 h evaluation)" in text
        and "the 1 run with other settings (trials, not in the table) 1.0 h" in text
    )


def test_differences_use_the_seeds_both_methods_have(tmp_path):
    for seed, success in ((0, 10.0), (1, 50.0)):
        _write(tmp_path, _protocol_flow("tcfmp_p1", seed, [success]), f"seed{seed}")
    _write(tmp_path, _protocol_flow("tcfmp_p4", 0, [20.0]), "seed0")
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    row = next(line for line in text.splitlines() if line.startswith("| TC-FMP, P4 - TC-FMP, P1 |"))
    # P4 - P1 on seed 0 alone (+10), not P4's seed 0 against P1's mean over seeds 0 and 1 (-10)
    assert row.startswith("| TC-FMP, P4 - TC-FMP, P1 | 0 | +10.0 (spread not measured (1 seed))")


def test_the_reference_line_uses_the_evaluation_seeds(tmp_path):
    reference = {
        "noise": "low", "episode_length": 300, "seeds": [*SEEDS, 100002],
        "do_nothing": {"returns": [-100.0, -120.0, -500.0], "successes": [0, 0, 0]},
        "expert": {"returns": [80.0, 90.0, 0.0], "successes": [1, 1, 0]},
    }  # fmt: skip
    (tmp_path / "insertion").mkdir(parents=True)
    (tmp_path / "insertion" / "reference_low.json").write_text(json.dumps(reference))
    _write(tmp_path, _protocol_flow("fmp", 0, [50.0]), "seed0")
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    assert (
        "References on the evaluation seeds 100000-100001 (the normalisation's): do-nothing mean return -110.0, "
        "expert 85.0 (success 100 %)." in text
    )


def test_the_evaluation_the_demonstrations_and_the_solver_are_the_protocols(tmp_path):
    import insertion_comparison

    from lerobot_tcfmp.data.insertion_demos import DEMO_FORMAT
    from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH

    assert (insertion_comparison.DEFAULT_CHECKPOINTS, insertion_comparison.DEFAULT_EVAL_EPISODES) == (
        EVALUATION["checkpoints"],
        EVALUATION["episodes"],
    )
    assert EVALUATION["max_episode_steps"] == EPISODE_LENGTH
    assert DEMOS == {"format": DEMO_FORMAT, "episodes": insertion_comparison.DATA_EPISODES}
    _write(tmp_path, _protocol_flow("fmp", 0, [50.0]), "seed0")
    heun = _protocol_flow("fmp", 1, [50.0])
    heun["policy_config"] = {**heun["policy_config"], "solver": "heun"}
    more = dict(_protocol_flow("fmp", 2, [50.0]), n_checkpoints=EVALUATION["checkpoints"] * 2)
    fewer = _protocol_flow("fmp", 3, [50.0])
    fewer["eval"] = {**fewer["eval"], "episodes_per_checkpoint": 10}
    raw = _protocol_flow("fmp", 4, [50.0])
    raw["data"] = {**raw["data"], "generation": {"format": 1}}
    for run in (heun, more, fewer, raw):
        _write(tmp_path, run, f"seed{run['seed']}")
    table, other = _split(tmp_path)
    assert [r["seed"] for r in table["low"]["fmp"]] == [0]
    assert sorted(r["seed"] for r in other["low"]["fmp"]) == [1, 2, 3, 4]
    why = comparison_protocol.differences(heun, CONFIG)
    assert len(why) == 1 and why[0].startswith("sampler:") and "'heun'" in why[0]


def test_the_prompt_sentence_follows_the_differences(tmp_path):
    for seed, (p1, p4) in enumerate(((10.0, 20.0), (50.0, 60.0))):
        _write(tmp_path, _protocol_flow("tcfmp_p1", seed, [p1]), f"seed{seed}")
        _write(tmp_path, _protocol_flow("tcfmp_p4", seed, [p4]), f"seed{seed}")
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    line = next(line for line in text.splitlines() if line.startswith("**The prompts**"))
    assert "noise low, seeds 0, 1: success +10.0 ± 28.3 (within the spread (+0.4 SE; 95 % needs 4.3 SE))" in line
    assert "neither support nor refute it at noise low" in line and "cannot test it yet at noise high" in line
    assert "By the normalised return (the success rate where it is not measured)" in line
    _write(tmp_path, _protocol_flow("tcfmp_p4", 2, [90.0]), "seed2")  # a third seed for both: all three compared
    _write(tmp_path, _protocol_flow("tcfmp_p1", 2, [11.0]), "seed2")
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    assert "seeds 0, 1, 2: success" in next(line for line in text.splitlines() if line.startswith("**The prompts**"))


def test_the_paper_sits_beside_table_two_and_the_setting_is_not_called_the_papers(tmp_path):
    reference = {
        "noise": "low", "episode_length": EVALUATION["max_episode_steps"], "seeds": SEEDS,
        "do_nothing": {"returns": [-100.0, -100.0], "successes": [0, 0]},
        "expert": {"returns": [100.0, 100.0], "successes": [1, 1]},
    }  # fmt: skip
    (tmp_path / "insertion").mkdir(parents=True)
    (tmp_path / "insertion" / "reference_low.json").write_text(json.dumps(reference))
    for seed, (p1, fmp) in enumerate(((10.0, 30.0), (12.0, 32.0))):  # return = success - 50
        _write(tmp_path, _protocol_flow("tcfmp_p1", seed, [p1]), f"seed{seed}")
        _write(tmp_path, _protocol_flow("fmp", seed, [fmp]), f"seed{seed}")
    text = "\n".join(report_insertion.insertion_sections(tmp_path, tmp_path / "BENCHMARKS.md"))
    assert "the paper's setting" not in text.replace("not the paper's setting", "")
    beside = text.split("### Beside the paper's Table II")[1]
    assert "200 human demonstrations with images, H_o / H_p / H_a = 4 / 8 / 4" in beside
    assert "| TC-FMP, P4 | high | not run | not run | not run | 78.0 | 81.3 | 129 s |" in beside
    assert "| Flow Matching Policy (FMP) | low | 40.5 ± 0.7 (40.0-41.0) |" in beside  # (return + 100) / 2
    # The paper ranks P1 (80.6) above FMP (72.1); ours the other way round, by 10 points of normalised return.
    assert "paper P1 80.6 > FMP 72.1; ours (normalised return) FMP 40.5 > P1 30.5." in beside
    assert "Ranked the other way round: 1 of 1 pairs: FMP - P1 +10.0 ± 0.7" in beside


def _final(root, seed: int, success: float) -> None:
    path = root / "insertion" / "failures" / f"{report_insertion.DAGGER_RECIPE}_seed{seed}_final.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    run = {"pc_success": success, "episodes": 100, "start_seed": 100000, "policy_overrides": {}}
    path.write_text(json.dumps(run))


def test_the_dagger_recipe_is_reported_apart_with_its_privileged_expert(tmp_path):
    ctx = Context(tmp_path, tmp_path / "BENCHMARKS.md")
    assert report_insertion.dagger_lines(ctx) == [] and report_insertion.table_two_headline(ctx) == []
    for seed, success in enumerate((94.0, 92.0, 89.0)):
        _final(tmp_path, seed, success)
    text = "\n".join(report_insertion.dagger_lines(ctx))
    assert "success 91.7 ± 2.5 (89.0-94.0) % over training seeds 0, 1, 2 (94 / 92 / 89 %)" in text
    assert "env seeds 100000-100099 (test range)" in text and report_insertion.PRIVILEGED in text
    assert "not a held-out estimate" in text and len(ctx.used) == 3
    (row,) = report_insertion.table_two_headline(ctx)
    assert row.result.startswith("91.7 ± 2.5 % success (3 training seeds); it needs DAgger with the privileged")
    assert row.command == report_insertion.DAGGER_COMMAND
