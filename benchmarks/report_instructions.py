"""BENCHMARKS.md's section on instructions in words the policy never saw (issue 45): the instruction guard's
rates (`<results>/instructions/guard.json`, `benchmarks/instruction_guard.py`), standard PushT per paraphrase
(`<results>/instructions/pusht/*.json`, `benchmarks/instructions_pusht.py`) and the two-goal PushT trained with
paraphrases (the `_para` recipes of `benchmarks/two_goal.py`). Registered with `report_sections`."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import instruction_sets
from report_sections import Context, section, seed_range
from report_stats import fmt_mean_std, read_json_files, spread
from report_two_goal import INSTRUCTION_VARIANTS, load_results

HEADING = "Instructions in other words"
BANK_LABELS = {
    "pusht_one_sentence": "PushT, the training sentence only",
    "pusht_paraphrase_table": "PushT, sentence + configs/instructions/pusht.json",
    "two_goal_one_sentence": "two-goal, the two training sentences only",
    "two_goal_paraphrase_table": "two-goal, sentences + configs/instructions/two_goal.json",
}


def portable_command(cmd: list[str]) -> str:
    """A recorded command as a user would type it here: no output and work folders, repository-relative paths."""
    out, skip = [], False
    for arg in cmd:
        if skip:
            skip = False
        elif arg in ("--out", "--work-dir", "--data-root"):
            skip = True
        else:
            out.append("configs/" + arg.split("/configs/", 1)[1] if "/configs/" in arg else arg)
    return " ".join(out)


def guard_lines(ctx: Context) -> list[str]:
    path = ctx.results / "instructions" / "guard.json"
    if not path.is_file():
        return []
    guard = json.loads(path.read_text())
    ctx.used.add(path)
    t = guard["threshold"]
    test_sets = [n for n in instruction_sets.TEST_SETS if all(n in b["rates"] for b in guard["banks"].values())]
    chosen_on = t.get("chosen_on", [instruction_sets.VALIDATION])
    held_out = [n for n in test_sets if n not in chosen_on]
    rows = []
    for name, bank in guard["banks"].items():
        for set_name in test_sets:
            r = bank["rates"][set_name]
            role = "held out" if set_name in held_out else "chose the threshold"
            goal = f"{r['pc_nearest_names_the_goal']:.0f}" if "pc_nearest_names_the_goal" in r else "-"
            mapped = f"{r['pc_task_map_names_the_goal']:.0f}" if "pc_task_map_names_the_goal" in r else "-"
            rows.append(
                f"| {BANK_LABELS.get(name, name)} | {set_name}.json ({role}) | {bank['known']} | "
                f"{r['pc_paraphrases_silent']:.0f} ({r['n_paraphrases']}) | "
                f"{r['pc_unrelated_fired']:.0f} ({r['n_unrelated']}) | {goal} | {mapped} |"
            )
        if len(held_out) > 1:  # the held-out sets pooled: counts, not a mean of percentages
            rates = [bank["rates"][n] for n in held_out]
            n_p, n_u = sum(r["n_paraphrases"] for r in rates), sum(r["n_unrelated"] for r in rates)
            silent = sum(round(r["pc_paraphrases_silent"] * r["n_paraphrases"] / 100) for r in rates)
            fired = sum(round(r["pc_unrelated_fired"] * r["n_unrelated"] / 100) for r in rates)
            rows.append(
                f"| {BANK_LABELS.get(name, name)} | {' + '.join(held_out)} pooled (held out) | {bank['known']} | "
                f"**{100 * silent / n_p:.0f}** ({n_p}) | **{100 * fired / n_u:.0f}** ({n_u}) | - | - |"
            )
    missed = sorted(
        {x["instruction"] for b in guard["banks"].values() for n in held_out for x in b["scores"][n]["unrelated"]
         if x["similarity"] >= t["threshold"]}
    )  # fmt: skip
    return [
        "### The instruction guard",
        "",
        f"Cosine similarity of an instruction's embedding ({guard['text_encoder']}) to the nearest instruction the "
        f"checkpoint knows; below the threshold the policy warns (`--policy.instruction_guard=warn`, the default), "
        f"refuses (`strict`) or stays silent (`off`). Threshold {t['threshold']:.2f}, chosen on "
        + ", ".join(f"benchmarks/instructions/{n}.json" for n in chosen_on)
        + f" pooled ({t['rule']}: paraphrases scored against the paraphrase tables from {t['gap'][1]:.2f}, "
        f"unrelated sentences up to {t['gap'][0]:.2f}); the guard's rates are held out only on "
        + (" and ".join(f"{n}.json" for n in held_out) or "no set")
        + ". The task map and the policies have not changed since test.json was written, so the goal columns are "
        "held out on every test set ("
        + "; ".join(f"{n}.json was written after {why}" for n, why in instruction_sets.WRITTEN_AFTER.items())
        + ", each before any change judged on it). Until session 36 the threshold was 0.58, chosen on "
        "validation.json alone; checkpoints saved before keep it. `python benchmarks/instruction_guard.py`.",
        "",
        "| what the checkpoint knows | set | known | paraphrases silent % (n) | unrelated fired % (n) | "
        "nearest known names the goal % | task map names the goal % |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
        "Unrelated held-out sentences the guard lets through: " + (", ".join(f'"{m}"' for m in missed) or "none") + ". "
        "A similarity guard cannot tell a different task about the same object from the task itself. Without a "
        "paraphrase table the checkpoint knows one sentence per task, and many paraphrases fall below the threshold "
        "(they are warned about; as the table below shows, such a policy does fail on them).",
        "",
    ]


def pusht_lines(ctx: Context) -> list[str]:
    runs = [
        r for r in read_json_files(ctx.results / "instructions" / "pusht") if r.get("benchmark") == "instructions_pusht"
    ]
    runs = [r for r in runs if ctx.include_quick or r["episodes"] >= 50]
    if not runs:
        return []
    ctx.use(runs)
    seeds = [s for r in runs for c in r["cells"] for s in c["seeds"]]
    summary, names = [], []
    per_text: dict[str, dict[str, float]] = {}
    by_variant: dict[tuple[str, float], list[tuple[int, float, float]]] = {}
    for r in runs:
        name = Path(r["_path"]).stem
        names.append(name)
        table = r["policy"].get("instruction_paraphrases")
        trained = "paraphrase table" if table else "one sentence"
        if r.get("instruction_mapping", "embedding") != "embedding":
            trained += f", mapped to the {r['instruction_mapping']}"
        if r["policy"].get("text_embedding_noise"):
            trained += f", text noise {r['policy']['text_embedding_noise']:g}"
        for w in sorted({c["w"] for c in r["cells"]}):
            cells = [c for c in r["cells"] if c["w"] == w]
            train = [c for c in cells if c["kind"] == "training"]
            paras = [c for c in cells if c["kind"].startswith("paraphrase")]
            if not train or not paras:
                continue
            p = spread([c["pc_success"] for c in paras])
            reward = statistics.fmean(c["avg_max_reward"] for c in paras)
            summary.append(
                f"| `{name}` | {trained} | {r['train']['seed']} | {w:g} | {train[0]['pc_success']:.0f} | "
                f"{fmt_mean_std(p)} | {min(c['pc_success'] for c in paras):.0f} | {reward:.3f} |"
            )
            for c in cells:
                per_text.setdefault(c["instruction"], {})[f"{name} w{w:g}"] = c["pc_success"]
            by_variant.setdefault((trained, w), []).append((r["train"]["seed"], train[0]["pc_success"], p["mean"]))
    columns = sorted({k for v in per_text.values() for k in v})
    sims = {
        t: v["similarity"]
        for r in runs
        for t, v in r["guard"].items()
        if not r["policy"].get("instruction_paraphrases")
    }
    detail = [
        f"| {text} | {sims.get(text, float('nan')):.2f} | " + " | ".join(
            f"{per_text[text][c]:.0f}" if c in per_text[text] else "-" for c in columns
        ) + " |"
        for text in per_text
    ]  # fmt: skip
    pooled = []
    for (trained, w), rows in sorted(by_variant.items()):
        if len({seed for seed, _, _ in rows}) < 2:
            continue
        sentence, paras = spread([t for _, t, _ in rows]), spread([m for _, _, m in rows])
        gap = spread([m - t for _, t, m in rows])
        pooled.append(
            f"| {trained} | {w:g} | {len(rows)} ({', '.join(str(seed) for seed, _, _ in sorted(rows))}) | "
            f"{fmt_mean_std(sentence)} | {fmt_mean_std(paras)} | {fmt_mean_std(gap)} |"
        )
    pooled_lines = (
        [
            "Over training seeds (mean ± std of the per-checkpoint numbers above; 'paraphrases - sentence': each "
            "checkpoint's paraphrase mean minus its training-sentence success, then over the checkpoints):",
            "",
            "| trained with | w | checkpoints (training seeds) | training sentence success % | paraphrases success % "
            "| paraphrases - sentence, points |",
            "|---|---|---|---|---|---|",
            *pooled,
            "",
        ]
        if pooled
        else []
    )
    return [
        "### Standard PushT",
        "",
        "The main job's config (`configs/pusht_state_cpu.json`) trained with its one sentence (as the main job) or "
        "with the PushT paraphrase table (`--policy.instruction_paraphrases=configs/instructions/pusht.json`), each "
        "checkpoint evaluated on its training sentence and on the 12 evaluation-only paraphrases of "
        f"benchmarks/instructions/test.json, {runs[0]['episodes']} episodes per instruction, env seeds "
        f"{seed_range(seeds)}. `python benchmarks/instructions_pusht.py --checkpoint <last> --name <name>`.",
        "",
        "| checkpoint | trained with | training seed | w | training sentence success % | paraphrases success % "
        "(mean ± std over paraphrases) | worst paraphrase % | paraphrases avg max reward |",
        "|---|---|---|---|---|---|---|---|",
        *summary,
        "",
        *pooled_lines,
        "Per instruction (success %; 'similarity': to the training sentence, what the guard of a one-sentence "
        "checkpoint sees):",
        "",
        "| instruction | similarity | " + " | ".join(columns) + " |",
        "|---|---|" + "---|" * len(columns),
        *detail,
        "",
    ]


def pusht_validation_lines(ctx: Context) -> list[str]:
    """The guidance scales tried on the validation instructions and seeds (`--set validation`)."""
    runs = read_json_files(ctx.results / "instructions" / "pusht" / "validation")
    runs = [r for r in runs if r.get("benchmark") == "instructions_pusht"]
    if not runs:
        return []
    ctx.use(runs)
    rows, seeds = [], []
    for r in runs:
        for w in sorted({c["w"] for c in r["cells"]}):
            cells = [c for c in r["cells"] if c["w"] == w]
            paras = [c["pc_success"] for c in cells if c["kind"] != "training"]
            train = [c["pc_success"] for c in cells if c["kind"] == "training"]
            seeds += [s for c in cells for s in c["seeds"]]
            rows.append(
                f"| `{Path(r['_path']).stem}` | {w:g} | {train[0]:.0f} | {statistics.fmean(paras):.1f} | "
                f"{min(paras):.0f} |"
            )
    return [
        "Guidance scale chosen on the validation instructions (benchmarks/instructions/validation.json, "
        f"{runs[0]['episodes']} episodes per instruction, env seeds {seed_range(seeds)}; rule fixed before the "
        "run: the w with the highest mean paraphrase success, ties to the smaller):",
        "",
        "| checkpoint | w | training sentence success % | validation paraphrases success % (mean) | worst % |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ]


def two_goal_lines(ctx: Context) -> list[str]:
    by_recipe = {
        k: v
        for k, v in load_results(ctx.results).items()
        if any(part in k for part in INSTRUCTION_VARIANTS) and "_validation" not in k
    }
    if not by_recipe:
        return []
    lines = ["### Two-goal PushT", ""]
    for recipe, results in sorted(by_recipe.items()):
        ctx.use(results)
        groups: dict[tuple, list[float]] = {}
        named: dict[tuple, list[float]] = {}
        seeds = []
        for r in results:
            for cell in r["checkpoints"][-1]["cells"].values():
                key = (
                    cell["goal"],
                    "paraphrases" if cell["kind"].startswith("paraphrase") else cell["kind"],
                    cell["w"],
                )
                groups.setdefault(key, []).append(cell["pc_success"])
                if cell.get("share_of_successes_at_named_goal") is not None:
                    named.setdefault(key, []).append(cell["share_of_successes_at_named_goal"])
                seeds += cell["seeds"]
        rows = []
        for key, v in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2] or 0)):
            goal, kind, w = key
            at_named = f"{statistics.fmean(named[key]):.0f}" if key in named else "-"
            w_text = "-" if w is None else f"{w:g}"
            rows.append(
                f"| {goal} | {kind} | {w_text} | {len(v)} | {statistics.fmean(v):.1f} | {min(v):.0f} | {at_named} |"
            )
        training_seeds = sorted(r["seed"] for r in results)
        mapping = results[0]["eval"].get("instruction_mapping", "embedding")
        ratios = []
        for goal in sorted({k[0] for k in groups}):
            para = [v for k, v in groups.items() if k[0] == goal and k[1] == "paraphrases"]
            match = [v for k, v in groups.items() if k[0] == goal and k[1] == "matching" and k[2] == 1.0]
            if para and match and statistics.fmean(match[0]):
                ratio = statistics.fmean(para[0]) / statistics.fmean(match[0])
                ratios.append(f"{goal} {100 * ratio:.0f} %")
        lines += [
            f"Recipe `{recipe}` (training seeds {training_seeds}; `{portable_command(results[0]['command'])}`, mapping "
            f"`{mapping}`), env seeds {seed_range(seeds)}, paraphrases "
            f"of {results[0]['eval'].get('instruction_set', 'benchmarks/instructions/test.json')}"
            + "".join(
                f" (evaluation only, written after {why})"
                for name, why in instruction_sets.WRITTEN_AFTER.items()
                if recipe.endswith(f"_{name}")
            )
            + ". Success % pooled over training seeds and, for `paraphrases`, over the 12 paraphrases of each goal "
            "(n = cells pooled); 'at named goal': share of successes at the goal the instruction names.",
            "",
            "| env goal | instruction | w | cells | success % (mean) | worst cell % | successes at named goal % |",
            "|---|---|---|---|---|---|---|",
            *rows,
            "",
            *(
                [f"Paraphrase success as a share of the matching instruction's (w = 1): {', '.join(ratios)}.", ""]
                if ratios
                else []
            ),
        ]
    return lines


def two_goal_validation_lines(ctx: Context) -> list[str]:
    """The instruction mappings tried on the validation instructions and seeds (`--instruction-set validation`)."""
    by_recipe = {k: v for k, v in load_results(ctx.results).items() if k.endswith("_validation")}
    if not by_recipe:
        return []
    rows, seeds = [], []
    for recipe, results in sorted(by_recipe.items()):
        ctx.use(results)
        for r in results:
            cells = list(r["checkpoints"][-1]["cells"].values())
            seeds += [s for c in cells for s in c["seeds"]]
            paras = [c["pc_success"] for c in cells if c["kind"].startswith("paraphrase")]
            matching = [c["pc_success"] for c in cells if c["kind"] == "matching"]
            named = [c["share_of_successes_at_named_goal"] for c in cells if c["kind"].startswith("paraphrase")]
            named = [x for x in named if x is not None]
            rows.append(
                f"| `{recipe}` | {r['seed']} | {r['eval'].get('instruction_mapping', 'embedding')} | "
                f"{statistics.fmean(matching):.1f} | {statistics.fmean(paras):.1f} | {min(paras):.0f} | "
                f"{statistics.fmean(named):.0f} |"
            )
    return [
        "Instruction mapping chosen on the validation instructions (benchmarks/instructions/validation.json, both "
        f"goals pooled, w = 1, env seeds {seed_range(seeds)}; rule fixed before the run: the mapping with the higher "
        "mean paraphrase success, ties to `embedding`):",
        "",
        "| recipe | training seed | mapping | matching success % (mean of goals) | validation paraphrases success % "
        "(mean) | worst % | successes at named goal % |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]


@section(45, HEADING)
def instructions_section(ctx: Context) -> list[str]:
    body = guard_lines(ctx) + pusht_lines(ctx) + pusht_validation_lines(ctx)
    body += two_goal_lines(ctx) + two_goal_validation_lines(ctx)
    if not body:
        return []
    intro = [
        "Does the policy understand an instruction in words it never saw (issue 45)? Paraphrases are evaluation-only "
        "(benchmarks/instructions/test.json, committed before any paraphrase training, 18b4874); settings are chosen "
        "on benchmarks/instructions/validation.json. Training phrasings are templates (configs/instructions/, "
        "experiments/training_phrasings.py).",
        "",
    ]
    return intro + body
