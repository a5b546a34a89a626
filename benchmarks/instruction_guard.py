"""The instruction guard's threshold and its rates (issue 45): sentence embeddings only, no rollout.

A policy knows the instructions it was trained on (`config.known_instructions`): its task sentences, plus their
phrasings when trained with a paraphrase table. For each such set ("bank") this measures the cosine similarity
of an instruction's embedding (all-MiniLM-L6-v2) to its nearest known instruction, the score the guard
thresholds. The default threshold is chosen on `instruction_sets.GUARD_CHOICE_SETS` (validation.json and the
test sets whose results had been read by session 36: test, test_v2, test_v3; paraphrases against unrelated
sentences, the banks with paraphrase tables pooled): the two-decimal threshold with the best balanced accuracy,
the middle of the run when several tie. Until session 36 it was chosen on validation.json alone (0.58, the
midpoint of a clean gap there), and the test sets showed that gap was too optimistic. The rates are reported on
every set; held out for the threshold are test_v4.json (written before this rule was run) and test_v5.json, for
everything else (the task map's goal, the nearest known instruction) every test set: the share of the 50
unrelated sentences of each the guard fires on, the share of paraphrases it stays silent on, and (two-goal) how
often the nearest known instruction, and the task `instruction_mapping="task"` maps the paraphrase to
(`instructions.task_map`), name its goal.

    python benchmarks/instruction_guard.py      # -> benchmarks/results/instructions/guard.json
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import logging
import sys
from datetime import UTC, datetime
from pathlib import Path

import instruction_sets  # benchmarks/: the committed instruction sets
import torch

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.envs.pusht_goal.goals import INSTRUCTIONS
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.instructions.guard import nearest_known
from lerobot_tcfmp.instructions.paraphrases import known_instructions, load_paraphrase_table, task_rows
from lerobot_tcfmp.instructions.task_map import TaskMap
from lerobot_tcfmp.nn.text import sentence_transformer_encode_fn
from lerobot_tcfmp.tcfmp.configuration_tcfmp import DEFAULT_TEXT_ENCODER

logger = logging.getLogger("instruction_guard")

TABLES = REPO_ROOT / "configs" / "instructions"
PUSHT_TASK = "Push the T-shaped gray block to goal zone in green."  # configs/pusht_state_cpu.json's instruction


def banks() -> dict[str, dict]:
    """The known-instruction sets of the checkpoints this repo trains: task -> (its instructions, its goal)."""
    pusht_table = load_paraphrase_table(TABLES / "pusht.json")
    two_goal_table = load_paraphrase_table(TABLES / "two_goal.json")
    goal_of = {sentence: goal for goal, sentence in INSTRUCTIONS.items()}

    def labelled(tasks, table):
        known = known_instructions(tasks, table)
        owner = {s: t for t in tasks for s in (t, *(table or {}).get(t, ()))}
        return {"known": known, "owner": [owner[s] for s in known], "task_rows": task_rows(known, tasks, table)}

    return {
        "pusht_one_sentence": {"task": "pusht", "table": False, **labelled([PUSHT_TASK], None)},
        "pusht_paraphrase_table": {"task": "pusht", "table": True, **labelled([PUSHT_TASK], pusht_table)},
        "two_goal_one_sentence": {"task": "two_goal", "table": False, **labelled(list(goal_of), None)},
        "two_goal_paraphrase_table": {"task": "two_goal", "table": True, **labelled(list(goal_of), two_goal_table)},
    }


def paraphrases_of(instruction_set: dict, task: str) -> list[tuple[str, str | None]]:
    """(paraphrase, its goal) for a task's paraphrases in an instruction set; goal None for standard PushT."""
    if task == "pusht":
        return [(p, None) for p in instruction_set["pusht"]]
    return [(p, goal) for goal, ps in instruction_set["two_goal"].items() for p in ps]


def choose_threshold(paraphrase_scores: list[float], unrelated_scores: list[float]) -> dict:
    """The rule of the module docstring: the two-decimal threshold with the best balanced accuracy (silent on
    paraphrases, firing on unrelated sentences); among equally good ones, the middle of their run (when the scores
    separate, the midpoint of the gap)."""

    def balanced(t: float) -> float:
        silent = sum(s >= t for s in paraphrase_scores) / len(paraphrase_scores)
        fires = sum(s < t for s in unrelated_scores) / len(unrelated_scores)
        return (silent + fires) / 2

    grid = [round(0.01 * i, 2) for i in range(101)]
    scores = [balanced(t) for t in grid]
    best = max(scores)
    first = scores.index(best)
    last = first
    while last + 1 < len(grid) and scores[last + 1] == best:
        last += 1
    return {
        "rule": "best balanced accuracy, middle of the best run",
        "threshold": grid[(first + last) // 2],
        "balanced_accuracy": best,
        "gap": [max(unrelated_scores), min(paraphrase_scores)],
    }


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks" / "results")
    args = p.parse_args(argv)
    encode = sentence_transformer_encode_fn(DEFAULT_TEXT_ENCODER)

    def embed(texts):
        return torch.as_tensor(encode(list(texts)))

    sets = {name: instruction_sets.load(name) for name in (instruction_sets.VALIDATION, *instruction_sets.TEST_SETS)}
    goal_of = {sentence: goal for goal, sentence in INSTRUCTIONS.items()}
    scored: dict[str, dict] = {}
    for bank_name, bank in banks().items():
        known_emb = embed(bank["known"])
        task_map = TaskMap(known_emb, bank["task_rows"])
        per_set = {}
        for set_name, instruction_set in sets.items():
            paras = paraphrases_of(instruction_set, bank["task"])
            para_emb = embed(p for p, _ in paras)
            sims, idx = nearest_known(para_emb, known_emb)
            mapped = task_map(para_emb).tolist()
            unrelated_sims, unrelated_idx = nearest_known(embed(instruction_set["unrelated"]), known_emb)
            per_set[set_name] = {
                "paraphrases": [
                    {
                        "instruction": text,
                        "goal": goal,
                        "similarity": s,
                        "nearest_known": bank["known"][i],
                        "nearest_goal": goal_of.get(bank["owner"][i]),
                        "task_map_goal": goal_of.get(bank["known"][m]),
                    }
                    for (text, goal), s, i, m in zip(paras, sims.tolist(), idx.tolist(), mapped, strict=True)
                ],
                "unrelated": [
                    {"instruction": text, "similarity": s, "nearest_known": bank["known"][i]}
                    for text, s, i in zip(
                        instruction_set["unrelated"], unrelated_sims.tolist(), unrelated_idx.tolist(), strict=True
                    )
                ],
            }
        scored[bank_name] = {"task": bank["task"], "paraphrase_table": bank["table"], "known": len(bank["known"]),
                             "scores": per_set}  # fmt: skip

    pooled = [b for b in scored.values() if b["paraphrase_table"]]
    choice = instruction_sets.GUARD_CHOICE_SETS
    chosen = choose_threshold(
        [x["similarity"] for b in pooled for n in choice for x in b["scores"][n]["paraphrases"]],
        [x["similarity"] for b in pooled for n in choice for x in b["scores"][n]["unrelated"]],
    )
    chosen["chosen_on"] = list(choice)
    threshold = chosen["threshold"]
    for bank_name, bank in scored.items():
        for set_name, s in bank["scores"].items():
            paras, unrelated = s["paraphrases"], s["unrelated"]
            rates = {
                "pc_paraphrases_silent": 100.0 * sum(x["similarity"] >= threshold for x in paras) / len(paras),
                "pc_unrelated_fired": 100.0 * sum(x["similarity"] < threshold for x in unrelated) / len(unrelated),
                "n_paraphrases": len(paras),
                "n_unrelated": len(unrelated),
            }
            if bank["task"] == "two_goal":
                rates["pc_nearest_names_the_goal"] = (
                    100.0 * sum(x["goal"] == x["nearest_goal"] for x in paras) / len(paras)
                )
                rates["pc_task_map_names_the_goal"] = (
                    100.0 * sum(x["goal"] == x["task_map_goal"] for x in paras) / len(paras)
                )
            bank.setdefault("rates", {})[set_name] = rates
            logger.info("%s, %s: %s", set_name, bank_name, rates)
    result = {
        "benchmark": "instruction_guard",
        "text_encoder": DEFAULT_TEXT_ENCODER,
        "threshold": chosen,
        "banks": scored,
        "command": ["python", "benchmarks/instruction_guard.py", *(argv if argv is not None else sys.argv[1:])],
        "machine": machine_info("cpu"),
        "git": git_info(),
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    path = args.out / "instructions" / "guard.json"
    write_json_atomic(path, result)
    logger.info("threshold %s -> %s", chosen, path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
