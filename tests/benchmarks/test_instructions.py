"""benchmarks/instruction_guard.py and benchmarks/instructions_pusht.py (issue 45), and their report section."""

import json
import sys

import instruction_sets
import pytest
import report_instructions
import report_sections
from benchmark_helpers import BENCH, REPO_ROOT, quick_comparison_checkpoint, run_script

from lerobot_tcfmp.tcfmp.configuration_tcfmp import INSTRUCTION_GUARD_THRESHOLD

SETS = REPO_ROOT / "benchmarks" / "instructions"


def test_evaluation_and_training_phrasings_are_apart():
    """Every instruction set is apart from the training phrasings and from every other set, each evaluation-only
    set has >= 10 paraphrases per task and 50 unrelated sentences of its own."""
    sets = {n: json.loads((SETS / f"{n}.json").read_text()) for n in instruction_sets.NAMES}
    assert sorted(p.stem for p in SETS.glob("*.json")) == sorted(instruction_sets.NAMES)
    training = set()
    for name in ("pusht", "two_goal"):
        table = json.loads((REPO_ROOT / "configs" / "instructions" / f"{name}.json").read_text())["paraphrases"]
        training |= set(table) | {p for ps in table.values() for p in ps}
    seen = set(training)
    for name, s in sets.items():
        own = [*s["pusht"], *(p for ps in s["two_goal"].values() for p in ps), *s["unrelated"]]
        assert len(set(own)) == len(own) and not set(own) & seen, name
        seen |= set(own)
        if name in instruction_sets.TEST_SETS:
            assert s["role"] == "test" and len(s["unrelated"]) == 50
            assert len(s["pusht"]) >= 10 and all(len(v) >= 10 for v in s["two_goal"].values())
    assert set(instruction_sets.GUARD_CHOICE_SETS) < set(instruction_sets.NAMES)


def test_the_guard_benchmark_chooses_the_configs_default_threshold(tmp_path):
    proc = run_script([sys.executable, BENCH / "instruction_guard.py", "--out", tmp_path], timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    fresh = json.loads((tmp_path / "instructions" / "guard.json").read_text())
    assert fresh["threshold"]["threshold"] == INSTRUCTION_GUARD_THRESHOLD  # the default is the measured one
    committed = json.loads((REPO_ROOT / "benchmarks/results/instructions/guard.json").read_text())
    assert committed["threshold"] == fresh["threshold"]
    held_out = set(instruction_sets.TEST_SETS) - set(instruction_sets.GUARD_CHOICE_SETS)
    assert fresh["threshold"]["chosen_on"] == list(instruction_sets.GUARD_CHOICE_SETS) and held_out
    for bank in fresh["banks"].values():
        assert set(bank["rates"]) == set(instruction_sets.NAMES)
        assert all(bank["rates"][n]["n_unrelated"] == 50 for n in instruction_sets.TEST_SETS)


def test_instructions_pusht_end_to_end_on_a_quick_checkpoint(tmp_path):
    """A quick TC-FMP P4 run (pusht_comparison.py --quick), then its training sentence and two paraphrases on 2
    short episodes each, a rerun that finds the file, and the report section over it."""
    out = tmp_path / "results"
    ckpt = quick_comparison_checkpoint(tmp_path, "tcfmp_p4")
    cmd = [sys.executable, BENCH / "instructions_pusht.py", "--checkpoint", ckpt, "--name", "quick", "--paraphrases",
           "2", "--episodes", "2", "--batch-size", "2", "--episode-length", "20", "--guidance", "1", "3",
           "--out", out]  # fmt: skip
    proc = run_script(cmd, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    r = json.loads((out / "instructions" / "pusht" / "quick.json").read_text())
    test = json.loads((SETS / "test.json").read_text())["pusht"]
    assert [(c["kind"], c["w"]) for c in r["cells"]] == [
        (k, w) for w in (1.0, 3.0) for k in ("training", "paraphrase0", "paraphrase1")
    ]
    assert [c["instruction"] for c in r["cells"][1:3]] == test[:2]
    assert r["cells"][0]["instruction"] == "Push the T-shaped gray block to goal zone in green."
    training = r["cells"][0]["instruction"]
    assert r["guard"][test[0]]["known_instructions"] == 1
    assert r["guard"][training]["similarity"] == pytest.approx(1.0, abs=1e-5)
    for c in r["cells"]:
        assert c["seeds"] == [100000, 100001] and 0 <= c["avg_max_reward"] <= 1
    again = run_script(cmd, timeout=300)
    assert again.returncode == 0 and "nothing to do" in again.stderr
    ctx = report_sections.Context(results=out, out=tmp_path / "B.md", include_quick=True)
    text = "\n".join(report_instructions.pusht_lines(ctx))
    assert "`quick` | one sentence | 0 | 3 |" in text and test[1] in text


def _two_goal_result(recipe: str, seed: int, instruction_set: str, matching: float, paraphrase: float) -> dict:
    cells = {}
    for goal in ("centre", "lower_right"):
        for kind, success in (("matching", matching), ("paraphrase0", paraphrase), ("paraphrase1", paraphrase - 10)):
            cells[f"{goal}/{kind}/w1.0"] = {
                "goal": goal, "kind": kind, "w": 1.0, "pc_success": success, "seeds": [100000, 100099],
                "share_of_successes_at_named_goal": 100.0,
            }  # fmt: skip
    return {
        "recipe": recipe, "complete": True, "quick": False, "method": "tcfmp", "seed": seed,
        "command": ["python", "benchmarks/two_goal.py", "--method", "tcfmp", "--seed", str(seed)],
        "eval": {"instruction_mapping": "task", "instruction_set": instruction_set},
        "checkpoints": [{"step": 20000, "cells": cells}],
    }  # fmt: skip


def test_the_two_goal_paraphrase_tables_name_their_instruction_set(tmp_path):
    """Each evaluation set's results are their own table, naming the set; the paraphrase share is per goal."""
    for recipe, name, para in (("w64_para_task", "test", 60.0), ("w64_para_task_test_v2", "test_v2", 70.0)):
        path = tmp_path / "two_goal" / "state" / recipe / "tcfmp" / "seed0.json"
        path.parent.mkdir(parents=True)
        path.write_text(json.dumps(_two_goal_result(recipe, 0, f"benchmarks/instructions/{name}.json", 80.0, para)))
    ctx = report_sections.Context(results=tmp_path, out=tmp_path / "BENCHMARKS.md")
    text = "\n".join(report_instructions.two_goal_lines(ctx))
    first, second = text.split("Recipe `w64_para_task_test_v2`")
    assert "paraphrases of benchmarks/instructions/test.json." in first
    assert "paraphrases of benchmarks/instructions/test_v2.json (evaluation only" in second
    assert "centre 69 %, lower_right 69 %" in first  # (60 + 50) / 2 / 80
    assert "centre 81 %, lower_right 81 %" in second  # (70 + 60) / 2 / 80


def _pusht_result(seed: int, sentence: float, paraphrases: list[float]) -> dict:
    sentence_text = "Push the T-shaped gray block to goal zone in green."
    texts = [sentence_text] + [f"paraphrase {i}" for i in range(len(paraphrases))]
    cells = [
        {"kind": "training" if i == 0 else f"paraphrase{i - 1}", "w": 1.0, "instruction": text, "pc_success": success,
         "avg_max_reward": 0.9, "seeds": [100000, 100099]}
        for i, (text, success) in enumerate(zip(texts, [sentence, *paraphrases], strict=True))
    ]  # fmt: skip
    return {
        "benchmark": "instructions_pusht", "episodes": 100, "instruction_mapping": "task", "cells": cells,
        "train": {"seed": seed}, "guard": {}, "policy": {"instruction_paraphrases": "configs/instructions/pusht.json"},
    }  # fmt: skip


def test_the_standard_pusht_table_pools_the_training_seeds(tmp_path):
    """Checkpoints of one variant at two or more training seeds get a row over the seeds: the sentence's success,
    the paraphrases' mean and the per-checkpoint gap (paraphrases - sentence), each mean ± std over seeds."""
    folder = tmp_path / "instructions" / "pusht"
    folder.mkdir(parents=True)
    for seed, sentence, paras in ((0, 70.0, [60.0, 66.0]), (1, 60.0, [62.0, 60.0])):
        (folder / f"para_seed{seed}_task.json").write_text(json.dumps(_pusht_result(seed, sentence, paras)))
    ctx = report_sections.Context(results=tmp_path, out=tmp_path / "B.md", include_quick=False)
    text = "\n".join(report_instructions.pusht_lines(ctx))
    # sentence 70 / 60 -> 65.0 ± 7.1; paraphrase means 63 / 61 -> 62.0 ± 1.4; gaps -7 / +1 -> -3.0 ± 5.7
    assert "| paraphrase table, mapped to the task | 1 | 2 (0, 1) | 65.0 ± 7.1 | 62.0 ± 1.4 | -3.0 ± 5.7 |" in text
    (folder / "para_seed1_task.json").unlink()
    assert "checkpoints (training seeds)" not in "\n".join(report_instructions.pusht_lines(ctx))
