"""benchmarks/two_goal.py: its cells, per-goal metrics, episode recorder and resumable result file, then the
whole run at its `--quick` budget (2 + 2 episodes converted, 4 training steps, 1 episode of 12 steps per cell)."""

import json
import sys

import gymnasium as gym
import numpy as np
import pytest
import report_two_goal
import two_goal
from benchmark_helpers import BENCH, REPO_ROOT, run_script
from gymnasium.vector import AutoresetMode

from lerobot_tcfmp.envs import PUSHT_GOAL_ID
from lerobot_tcfmp.envs.pusht_goal.goals import INSTRUCTIONS

PARAPHRASES = two_goal.instruction_set("test")


def test_cells_cover_every_instruction_kind_and_guidance():
    cells = two_goal.eval_cells("tcfmp", [1.0, 2.0, 3.0, 5.0])
    keys = [two_goal.cell_key(c) for c in cells]
    assert len(keys) == len(set(keys)) == 2 * ((2 + len(PARAPHRASES["centre"])) * 4 + 1)
    by_key = {two_goal.cell_key(c): c for c in cells}
    swapped = by_key["lower_right/swapped/w5.0"]
    assert swapped["instruction"] == INSTRUCTIONS["centre"] and swapped["named_goal"] == "centre"
    assert by_key["centre/empty/w-"]["instruction"] == "" and by_key["centre/empty/w-"]["named_goal"] is None
    assert by_key["centre/paraphrase2/w1.0"]["instruction"] == PARAPHRASES["centre"][2]
    assert all(c["instruction"] not in INSTRUCTIONS.values() for c in cells if c["kind"].startswith("paraphrase"))
    assert [two_goal.cell_key(c) for c in two_goal.eval_cells("fmp", [3.0])] == [
        "centre/matching/w-",
        "lower_right/matching/w-",
    ]


def test_controls_can_run_at_fewer_guidance_scales_than_the_matching_instruction():
    cells = two_goal.eval_cells("tcfmp", [1.0, 2.0, 3.0, 5.0], control_guidance=[1.0])
    n_controls = 1 + len(PARAPHRASES["centre"])  # swapped + paraphrases, per goal
    assert len(cells) == 2 * (4 + n_controls + 1)
    assert {c["w"] for c in cells if c["kind"] == "matching"} == {1.0, 2.0, 3.0, 5.0}
    assert {c["w"] for c in cells if c["kind"] not in ("matching", "empty")} == {1.0}


def test_recipe_tag_names_the_budget():
    assert two_goal.recipe_tag([64, 128, 256], 128, 10000) == "w64_b128_10k"
    assert two_goal.recipe_tag([16, 32], 8, 4) == "w16_b8_4"


def _result(method: str, seed: int, down_dims: list[int], steps: int, success: float) -> dict:
    cell = {"goal": "centre", "kind": "matching", "w": 1.0, "pc_success": success, "avg_max_reward": 0.9}
    cell |= {"pc_reached_other_goal": 0.0, "share_of_successes_at_named_goal": 100.0}
    return {
        "method": method,
        "seed": seed,
        "complete": True,
        "quick": False,
        "down_dims": down_dims,
        "batch_size": 64,
        "steps": steps,
        "policy_config": {"optimizer_lr": 1e-3},
        "eval": {"guidance": [1.0]},
        "checkpoints": [{"step": steps, "cells": {"centre/matching/w1.0": cell}}],
    }


def test_report_never_averages_runs_of_different_recipes(tmp_path):
    runs = {
        "w32_b64_20k/tcfmp/seed0.json": _result("tcfmp", 0, [32, 64], 20000, 40.0),
        "w32_b64_20k/tcfmp/seed1.json": _result("tcfmp", 1, [32, 64], 20000, 60.0),
        "w64_b64_10k/tcfmp/seed0.json": _result("tcfmp", 0, [64, 128], 10000, 90.0),
    }
    for rel, r in runs.items():
        path = tmp_path / "two_goal/state" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r))
    assert set(report_two_goal.load_results(tmp_path)) == {"w32_b64_20k", "w64_b64_10k"}
    text = two_goal.report_markdown(tmp_path)
    assert "### Recipe `w32_b64_20k`" in text and "### Recipe `w64_b64_10k`" in text
    rows = [line for line in text.splitlines() if line.startswith("| tcfmp")]
    assert rows == [
        # sample std (ddof = 1) over seeds, none shown for one seed
        "| tcfmp | centre | matching | 1.0 | 2 | 50.0 ± 14.1 | 90.0 ± 0.0 | 0.0 ± 0.0 | 100.0 ± 0.0 |",
        "| tcfmp | centre | matching | 1.0 | 1 | 90.0 | 90.0 | 0.0 | 100.0 |",
    ]
    plot = report_two_goal.plot_guidance(tmp_path, tmp_path / "guidance.png")
    assert plot is not None and plot.stat().st_size > 0
    assert report_two_goal.plot_guidance(tmp_path / "none", tmp_path / "none.png") is None


def test_default_steps_match_the_epochs_per_goal_and_its_recipe_leads_the_report(tmp_path):
    config = two_goal.mode_defaults("state")
    assert two_goal.default_steps() == 2 * config["steps"]  # 2 goals' sets, about twice the frames
    tags = {}
    for steps in (config["steps"], two_goal.default_steps()):
        r = _result("tcfmp", 0, config["down_dims"], steps, 50.0) | {"batch_size": config["batch_size"]}
        tags[steps] = two_goal.recipe_tag(r["down_dims"], r["batch_size"], steps)
        path = tmp_path / "two_goal/state" / tags[steps] / "tcfmp/seed0.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r))
    headings = [line for line in two_goal.report_markdown(tmp_path).splitlines() if line.startswith("### Recipe")]
    assert len(headings) == 2
    assert headings[0].startswith(f"### Recipe `{tags[two_goal.default_steps()]}` (the benchmark's default")
    assert headings[1] == f"### Recipe `{tags[config['steps']]}`"


def _episode(centre: float, lower_right: float) -> dict:
    cov = {"centre": centre, "lower_right": lower_right}
    return {"max_coverage": cov, "final_coverage": cov}


def test_goal_metrics_show_pushes_to_the_wrong_goal():
    # lower-right env, the centre instruction (swapped): 2 of 4 episodes pushed to the centre, 1 to the env goal
    episodes = [_episode(0.97, 0.0), _episode(0.99, 0.1), _episode(0.0, 0.96), _episode(0.3, 0.2)]
    m = two_goal.goal_metrics(episodes, env_goal="lower_right", named_goal="centre")
    assert m["pc_reached"] == {"centre": 50.0, "lower_right": 25.0}
    assert m["pc_reached_other_goal"] == 50.0 and m["pc_at_named_goal"] == 50.0
    assert m["share_of_successes_at_named_goal"] == pytest.approx(100 * 2 / 3)
    assert m["mean_final_coverage"]["centre"] == pytest.approx((0.97 + 0.99 + 0.3) / 4)
    none = two_goal.goal_metrics([_episode(0.1, 0.1)], env_goal="centre", named_goal="centre")
    assert none["share_of_successes_at_named_goal"] is None
    assert "pc_at_named_goal" not in two_goal.goal_metrics(episodes, env_goal="centre", named_goal=None)


def test_recorder_keeps_only_the_seeded_episode_of_each_sub_env():
    """LeRobot keeps stepping finished sub-envs (same-step autoreset): those steps are not recorded."""
    recorders = []

    def make_one():
        env = two_goal.GoalCoverageRecorder(gym.make(PUSHT_GOAL_ID, goal="lower_right", max_episode_steps=5))
        recorders.append(env)
        return env

    vec = gym.vector.SyncVectorEnv([make_one] * 2, autoreset_mode=AutoresetMode.SAME_STEP)
    obs, _ = vec.reset(seed=[11, 12])
    for _ in range(8):  # 5 steps end the episodes (truncation), 3 more run on autoreset episodes
        obs, *_ = vec.step(obs[:, 2:4].astype(np.float32) + 30.0)  # push towards the block
    vec.close()
    for recorder, seed in zip(recorders, (11, 12), strict=True):
        rec = recorder.episodes[seed]
        assert list(recorder.episodes) == [seed] and rec["steps"] == 5 and rec["done"]
        assert set(rec["final_coverage"]) == {"centre", "lower_right"} and len(rec["final_block_pose"]) == 3
        assert all(rec["max_coverage"][g] >= rec["final_coverage"][g] for g in rec["final_coverage"])


def test_run_cells_resumes_from_the_partial_file(tmp_path):
    cells = two_goal.eval_cells("tcfmp", [1.0, 3.0], n_paraphrases=1)
    checkpoints = [(4, tmp_path / "m")]
    partial = tmp_path / "seed0.partial.json"
    calls = []

    def evaluate(model_dir, cell):
        calls.append(two_goal.cell_key(cell))
        if len(calls) == 3:
            raise KeyboardInterrupt  # killed mid-run
        return {"pc_success": 1.0}

    with pytest.raises(KeyboardInterrupt):
        two_goal.run_cells({"method": "tcfmp"}, checkpoints, cells, evaluate, partial)
    saved = json.loads(partial.read_text())
    assert list(saved["checkpoints"][0]["cells"]) == calls[:2]
    calls.clear()
    result = two_goal.run_cells(
        saved, checkpoints, cells, lambda m, c: calls.append(two_goal.cell_key(c)) or {}, partial
    )
    assert calls == [two_goal.cell_key(c) for c in cells][2:]  # only the missing cells
    assert list(result["checkpoints"][0]["cells"]) == [two_goal.cell_key(c) for c in cells]


def test_quick_run_writes_a_result_per_goal_and_instruction(tmp_path):
    out = tmp_path / "results"
    cmd = [
        sys.executable,
        BENCH / "two_goal.py",
        "--method",
        "tcfmp",
        "--seed",
        "0",
        "--quick",
        "--out",
        out,
        "--data-root",
        tmp_path / "data",
        "--paraphrases",
        REPO_ROOT / "configs/instructions/two_goal.json",
    ]
    proc = run_script(cmd, timeout=300)
    assert proc.returncode == 0, proc.stderr[-5000:]
    path = out / "two_goal/state/w16_b8_4_para/tcfmp/seed0.json"  # the --quick budget's tag, trained with paraphrases
    assert sorted(p.name for p in path.parent.iterdir()) == ["seed0.json"]  # the partial file is gone
    r = json.loads(path.read_text())
    assert r["complete"] and r["quick"] and r["data"]["episodes"] == 4
    assert r["policy_config"]["instruction"] is None and r["policy_config"]["use_text"] is True
    assert r["policy_config"]["instruction_paraphrases"].endswith("configs/instructions/two_goal.json")
    table = json.loads((REPO_ROOT / "configs/instructions/two_goal.json").read_text())["paraphrases"]
    assert len(r["policy_config"]["known_instructions"]) == sum(1 + len(v) for v in table.values())
    (ckpt,) = r["checkpoints"]
    assert ckpt["step"] == 4 and len(ckpt["cells"]) == 8
    for key, cell in ckpt["cells"].items():
        assert key == two_goal.cell_key(cell) and cell["seeds"] == [100000]
        assert set(cell["pc_reached"]) == {"centre", "lower_right"}
        assert len(cell["final_block_poses"]) == 1 and len(cell["final_block_poses"][0]) == 3
        # LeRobot's max reward is the recorded coverage of the env's goal, by gym-pusht's reward rule
        assert cell["max_rewards"][0] == pytest.approx(min(1.0, cell["max_coverage"][0][cell["goal"]] / 0.95))
    assert ckpt["cells"]["lower_right/swapped/w3.0"]["instruction"] == INSTRUCTIONS["centre"]
    again = run_script(cmd, timeout=300)
    assert again.returncode == 0 and "nothing to do" in again.stderr
    assert two_goal.report_markdown(out) == ""  # quick results are never numbers
