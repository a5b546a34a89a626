"""BENCHMARKS.md's two-goal PushT section, from `benchmarks/two_goal.py`'s result files, and the conventions both
share: the training recipe's tag in result paths (`recipe_tag`) and the benchmark's default budget.

Reads `<results>/two_goal/state/<recipe>/<method>/seed<S>.json`. The section shows the default recipe (the state
config at `STEPS_PER_CONFIG_STEP` x its steps); the other recipes are trials
(docs/experiments/two_goal_recipes.md). `report_markdown` / `plot_guidance` render any set of recipes
(`python benchmarks/two_goal.py --report`: all of them). Runs of different recipes are never averaged.
"""

from __future__ import annotations

import json
from pathlib import Path

from report_sections import EVAL_START_SEED, Context, HeadlineRow, headline, section, seed_range
from report_stats import spread

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT
from lerobot_tcfmp.benchmarking.pusht import mode_defaults
from lerobot_tcfmp.envs.pusht_goal.goals import GOAL_NAMES

HEADING = "Two-goal PushT"
RECIPES_DOC = REPO_ROOT / "docs" / "experiments" / "two_goal_recipes.md"
# Training steps = this x the state config's: the two-goal set has 50,294 frames, 1.96 x the standard set's 25,650,
# so twice the steps give each goal the epochs the PushT recipe (issue 13) was tuned for. Measured (TC-FMP, w = 1,
# 100 episodes per goal, 3 seeds, docs/experiments/two_goal_recipes.md): centre / lower right 58.3 / 63.0 % at 1x
# against 70.3 / 81.0 % at 2x (BENCHMARKS.md "Two-goal PushT").
STEPS_PER_CONFIG_STEP = 2
# Recipe-tag parts of the instruction variants (`two_goal.py --paraphrases / --text-embedding-noise /
# --instruction-mapping task / --instruction-set validation`), reported by report_instructions.py.
INSTRUCTION_VARIANTS = ("_para", "_noise", "_task", "_validation")


def default_steps() -> int:
    """The benchmark's default training steps: `STEPS_PER_CONFIG_STEP` x the state config's."""
    return STEPS_PER_CONFIG_STEP * mode_defaults("state")["steps"]


def recipe_tag(down_dims: list[int], batch_size: int, steps: int) -> str:
    """The training budget's name in result paths and the report, e.g. `w64_b128_10k`: runs of different
    recipes are never averaged together."""
    step_tag = f"{steps // 1000}k" if steps % 1000 == 0 else str(steps)
    return f"w{down_dims[0]}_b{batch_size}_{step_tag}"


def default_recipe() -> str:
    defaults = mode_defaults("state")
    return recipe_tag(defaults["down_dims"], defaults["batch_size"], default_steps())


def result_recipe(r: dict) -> str:
    """A result file's recipe tag (files written before tags existed carry none: computed from its budget)."""
    return r.get("recipe") or recipe_tag(r["down_dims"], r["batch_size"], r["steps"])


def load_results(out: Path) -> dict[str, list[dict]]:
    """Complete, non-quick result files under `<out>/two_goal/state/<recipe>/<method>/`, by recipe tag."""
    by_recipe: dict[str, list[dict]] = {}
    for f in sorted((out / "two_goal" / "state").glob("*/*/seed*.json")):
        if ".partial" in f.name:
            continue
        r = json.loads(f.read_text())
        if r.get("complete") and not r.get("quick"):
            r["_path"] = str(f)
            by_recipe.setdefault(result_recipe(r), []).append(r)
    return by_recipe


def summary_rows(results: list[dict]) -> list[dict]:
    """One row per (method, env goal, kind, w) of the LAST checkpoint, mean and sample std over training seeds."""
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        for cell in r["checkpoints"][-1]["cells"].values():
            groups.setdefault((r["method"], cell["goal"], cell["kind"], cell["w"]), []).append(cell)
    rows = []

    def stat(values):
        # report_stats.spread: mean and sample std (ddof = 1, as every other table); std None for one seed
        values = [v for v in values if v is not None]
        if not values:
            return (None, None)
        s = spread(values)
        return (s["mean"], s["std"])

    for (method, goal, kind, w), cells in sorted(groups.items(), key=lambda kv: str(kv[0])):
        rows.append(
            {
                "method": method,
                "goal": goal,
                "kind": kind,
                "w": w,
                "seeds": len(cells),
                "pc_success": stat([c["pc_success"] for c in cells]),
                "avg_max_reward": stat([c["avg_max_reward"] for c in cells]),
                "pc_reached_other_goal": stat([c["pc_reached_other_goal"] for c in cells]),
                "share_at_named_goal": stat([c.get("share_of_successes_at_named_goal") for c in cells]),
            }
        )
    return rows


def _fmt(mean_std, scale: float = 1.0) -> str:
    mean, std = mean_std
    if mean is None:
        return "-"
    return f"{mean * scale:.1f}" if std is None else f"{mean * scale:.1f} ± {std * scale:.1f}"


def _seeds(r: dict) -> range:
    e = r.get("eval") or {}
    start = e.get("start_seed", EVAL_START_SEED)
    return range(start, start + e.get("episodes_per_cell", 0))


def report_markdown(out: Path, recipes: list[str] | None = None) -> str:
    """Markdown: one table per recipe (the benchmark's default one first; `recipes`: only those) of every
    complete result file under `<out>/two_goal/state/`; "" when there is none."""
    current = default_recipe()
    by_recipe = load_results(out)
    lines: list[str] = []
    for tag in sorted(by_recipe, key=lambda t: (t != current, t)):
        if recipes is not None and tag not in recipes:
            continue
        results = by_recipe[tag]
        r0 = results[0]
        mark = ""
        if tag == current:
            mark = f" (the benchmark's default: `configs/pusht_state_cpu.json`, its steps x {STEPS_PER_CONFIG_STEP})"
        lines += [
            f"### Recipe `{tag}`{mark}",
            "",
            f"U-Net widths {tuple(r0['down_dims'])}, batch {r0['batch_size']}, {r0['steps']} steps, lr "
            f"{r0['policy_config'].get('optimizer_lr')}; swapped and paraphrased instructions at w = "
            f"{', '.join(str(w) for w in r0['eval'].get('control_guidance', r0['eval']['guidance']))}; "
            f"env seeds {seed_range(s for r in results for s in _seeds(r))} in each goal's env.",
            "",
            "| method | env goal | instruction | w | seeds | success % | avg max reward x 100 | "
            "reached other goal % | successes at named goal % |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for row in summary_rows(results):
            lines.append(
                f"| {row['method']} | {row['goal']} | {row['kind']} | {row['w'] if row['w'] is not None else '-'} "
                f"| {row['seeds']} | {_fmt(row['pc_success'])} | {_fmt(row['avg_max_reward'], 100)} "
                f"| {_fmt(row['pc_reached_other_goal'])} | {_fmt(row['share_at_named_goal'])} |"
            )
        lines.append("")
    return "\n".join(lines)


def plot_guidance(out: Path, path: Path, recipes: list[str] | None = None) -> Path | None:
    """One panel per env goal: TC-FMP's success with the matching instruction against w (mean ± std over
    training seeds, one line per recipe; `recipes`: only those), the empty instruction and FMP as horizontal
    lines. None without data."""
    by_recipe = {t: r for t, r in load_results(out).items() if recipes is None or t in recipes}
    if not by_recipe:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(GOAL_NAMES), figsize=(5 * len(GOAL_NAMES), 4), sharey=True)
    for color, (tag, results) in zip(plt.rcParams["axes.prop_cycle"].by_key()["color"], sorted(by_recipe.items())):
        rows = summary_rows(results)
        for ax, goal in zip(axes, GOAL_NAMES, strict=True):
            pts = sorted(
                (r["w"], *r["pc_success"], r["seeds"])
                for r in rows
                if r["method"] == "tcfmp" and r["goal"] == goal and r["kind"] == "matching" and r["w"] is not None
            )
            if pts:
                ax.errorbar(
                    [p[0] for p in pts],
                    [p[1] for p in pts],
                    yerr=[p[2] or 0.0 for p in pts],
                    marker="o",
                    capsize=3,
                    color=color,
                    label=f"TC-FMP, matching ({tag}, {max(p[3] for p in pts)} seeds)",
                )
            for r in rows:
                if r["goal"] != goal or r["pc_success"][0] is None:
                    continue
                if r["method"] == "fmp":
                    ax.axhline(r["pc_success"][0], color=color, linestyle="--", label=f"FMP ({tag})")
                elif r["method"] == "tcfmp" and r["kind"] == "empty":
                    ax.axhline(r["pc_success"][0], color=color, linestyle=":", label=f"TC-FMP, empty text ({tag})")
    for ax, goal in zip(axes, GOAL_NAMES, strict=True):
        ax.set_title(f"env goal: {goal}")
        ax.set_xlabel("guidance scale w")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success % (100 episodes per seed)")
    legend = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    if legend:
        axes[-1].legend(list(legend.values()), list(legend), fontsize=7, loc="best")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


@section(40, HEADING)
def two_goal_section(ctx: Context) -> list[str]:
    """The default recipe's table and guidance plot, if any run of it is complete."""
    by_recipe = load_results(ctx.results)
    current = default_recipe()
    if current not in by_recipe:
        return []
    ctx.use(by_recipe[current])
    results = by_recipe[current]
    episodes = "/".join(sorted({str(r["eval"].get("episodes_per_cell")) for r in results}))
    plot = plot_guidance(ctx.results, ctx.results / "two_goal" / "guidance.png", [current])
    # the instruction variants (issue 45: `_para`, `_noise...`, `_task`, `_validation`) have their own section
    others = sorted(t for t in by_recipe if t != current and not any(v in t for v in INSTRUCTION_VARIANTS))
    has_fmp = any(r["method"] == "fmp" for r in results)
    lines = [
        "The instruction is the only goal signal. State mode: 206 human episodes with the goal in the centre and "
        "151 with it at the lower right, each episode's task naming its goal; the state holds no goal, so only the "
        f"text can say where to push. Each cell: the last checkpoint, {episodes} episodes in "
        "`lerobot_tcfmp/PushTGoal-v0` with that goal, env seeds "
        f"{seed_range(s for r in results for s in _seeds(r))}, mean ± sample std over training seeds (one seed: the "
        "mean alone). Instruction kinds: `matching` names the env's goal, `swapped` the other goal, "
        "`paraphrase<i>` the env's goal in words never seen in training, `empty` the null condition (the no-text "
        "control). 'Reached other goal': episodes whose block covered the other goal (> 0.95) at some step. "
        f"`python benchmarks/two_goal.py --method tcfmp --seed S` (the benchmark's default recipe: the state config "
        f"at {STEPS_PER_CONFIG_STEP} x its steps, matched epochs per goal, a budget chosen by the trials of "
        "docs/experiments/two_goal_recipes.md on this same test range; the w values are all shown, none chosen).",
        "",
        report_markdown(ctx.results, [current]),
    ]
    if others:
        doc = ctx.link(RECIPES_DOC)
        lines += [
            f"Other recipes in the result files (trials, never averaged with this one): {', '.join(others)}"
            + ("" if has_fmp else "; FMP (no text) ran only at those")
            + f": [{doc}]({doc}).",
            "",
        ]
    if plot is not None:
        lines += [f"![two-goal success against w]({ctx.link(plot)})", ""]
    return lines


@headline(40)
def two_goal_headline(ctx: Context) -> list[HeadlineRow]:
    results = load_results(ctx.results).get(default_recipe())
    if not results:
        return []
    rows = [r for r in summary_rows(results) if r["method"] == "tcfmp" and r["kind"] == "matching"]
    if not rows:
        return []
    ws = sorted({r["w"] for r in rows})
    w = min(ws)  # w = 1 where run: no guidance
    parts = [f"{r['goal'].replace('_', ' ')} {_fmt(r['pc_success'])} %" for r in rows if r["w"] == w]
    n = max(r["seeds"] for r in rows)
    episodes = "/".join(sorted({str(r["eval"]["episodes_per_cell"]) for r in results}))
    return [
        HeadlineRow(
            40,
            "Two-goal PushT, TC-FMP with the instruction naming the env's goal",
            f"success at each goal: {', '.join(parts)} (w = {w:g}; {n} training seeds; swapped instruction 0 %)"
            if _swapped_zero(results)
            else f"success at each goal: {', '.join(parts)} (w = {w:g}; {n} training seeds)",
            f"{episodes} episodes per goal and seed, env seeds {seed_range(s for r in results for s in _seeds(r))}",
            "python benchmarks/two_goal.py --method tcfmp --seed S",
            HEADING,
        )
    ]


def _swapped_zero(results: list[dict]) -> bool:
    rows = [r for r in summary_rows(results) if r["method"] == "tcfmp" and r["kind"] == "swapped"]
    return bool(rows) and all(r["pc_success"][0] == 0.0 for r in rows)
