"""BENCHMARKS.md's main-job section: the README's `bash examples/pusht_main.sh` (state PushT, CPU) at the
committed config, and its learning curve.

Reads `<results>/recipe/main_job/<recipe>/seed<S>.json` (`benchmarks/main_job.py`): the section shows the recipe
whose settings are the committed config's (`default_recipe`); the other recipes are trials
(docs/experiments/pusht_recipe_trials.md). Also `<results>/main_job_eval/*.json`: the main job's own
evaluation (`EVAL_ONLY=1`) of another run's checkpoint.
"""

from __future__ import annotations

import json
import re
import statistics
from pathlib import Path

from report_sections import EVAL_START_SEED, Context, HeadlineRow, headline, section, seed_range
from report_stats import read_json_files

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT
from lerobot_tcfmp.benchmarking.pusht import MODE_CONFIGS

HEADING = "PushT main job (state, CPU)"
MAIN_JOB_COMMAND = "SEED=S bash examples/pusht_main.sh"
TRIALS_DOC = REPO_ROOT / "docs" / "experiments" / "pusht_recipe_trials.md"


def load_recipes(path: Path) -> dict[str, list[dict]]:
    """recipe -> its main-job result files (one per training seed) under `path/<recipe>/`."""
    return {d.name: runs for d in sorted(path.glob("*")) if d.is_dir() and (runs := read_json_files(d))}


def _ms(values: list[float], digits: int = 1) -> str:
    if not values:
        return "not measured"
    if len(values) == 1:
        return f"{values[0]:.{digits}f} (1 seed)"
    return f"{statistics.mean(values):.{digits}f} ± {statistics.stdev(values):.{digits}f}"


def recipe_line(run: dict) -> str:
    cfg, tc = run["policy_config"], run["train_config"]
    return (
        f"U-Net widths {cfg['down_dims']}, {tc['steps']} steps at batch {tc['batch_size']}, AdamW lr "
        f"{cfg['optimizer_lr']:g} ({cfg['scheduler_warmup_steps']} warm-up steps, then cosine decay to 0), EMA "
        f"{'on' if cfg.get('use_ema') else 'off'}, sampling {cfg['solver']}-{cfg['num_inference_steps']}, "
        f"w = {cfg['guidance_scale']:g}, H_a = {cfg['n_action_steps']}"
    )


def policy_flags_off_config(command: str, policy: dict) -> list[str]:
    """The `--policy.<field>=<value>` flags of a recorded main-job command that the config's `policy` does not
    hold (a field it leaves at the default, or another value): such a run is a variant, not the main job."""
    off = []
    for name, text in re.findall(r"--policy\.(\w+)=([^\s']+)", command):
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        if name not in policy or policy[name] != value:
            off.append(f"--policy.{name}={text}")
    return off


def default_recipe(by_recipe: dict[str, list[dict]], config_path: Path) -> str | None:
    """The recipe whose policy/training settings equal the committed state config's, if any; of several (the
    config's settings run as flags and as the config itself), the one with the most training seeds. A run
    on another dataset (`--dataset.*` flags) or with a policy flag the config does not hold (e.g.
    `--policy.instruction_paraphrases=...`) is never the default."""
    if not config_path.is_file():
        return None
    cfg = json.loads(config_path.read_text())
    keys = ("down_dims", "optimizer_lr", "solver", "num_inference_steps", "guidance_scale", "n_action_steps", "use_ema")
    matching = []
    for recipe, runs in by_recipe.items():
        r = runs[0]
        same_policy = all(r["policy_config"].get(k) == cfg["policy"].get(k) for k in keys)
        train = r["train_config"]
        same_training = (train["steps"], train["batch_size"]) == (cfg["steps"], cfg["batch_size"])
        other_data = "--dataset." in r.get("command", "")  # e.g. fbc: the config's settings on other data
        variant = policy_flags_off_config(r.get("command", ""), cfg["policy"])  # e.g. para: a field set by flag
        if same_policy and same_training and not other_data and not variant:
            matching.append((-len(runs), recipe))
    return min(matching)[1] if matching else None


def main_job_runs(results_dir: Path, config_path: Path | None = None) -> tuple[str | None, list[dict], int]:
    """(the default recipe, its runs by training seed, how many other recipes have result files)."""
    by_recipe = load_recipes(results_dir / "recipe" / "main_job")
    recipe = default_recipe(by_recipe, config_path or MODE_CONFIGS["state"])
    runs = sorted(by_recipe.get(recipe, []), key=lambda r: r["seed"])
    return recipe, runs, len(by_recipe) - (recipe is not None)


def _seeds(run: dict) -> range:
    return range(run["eval_start_seed"], run["eval_start_seed"] + run["n_episodes"])


def main_job_table(recipe: str, runs: list[dict]) -> list[str]:
    r0 = runs[0]
    lines = [
        f"Each row: one run of the main job (`configs/pusht_state_cpu.json`: {recipe_line(r0)}; instruction "
        f'"{r0["policy_config"].get("instruction")}" = Table I\'s P4), evaluated by lerobot-eval on '
        f"{r0['n_episodes']} episodes, env seeds {seed_range(s for r in runs for s in _seeds(r))}; recorded by "
        f"`python benchmarks/main_job.py --recipe {recipe} --seed S`. Wall time: the whole job (conversion, "
        "training, evaluation) on 2 CPU cores. The recipe was chosen among the trials of "
        "docs/experiments/pusht_recipe_trials.md, which were evaluated on these same test seeds.",
        "",
        "| training seed | success % | avg max reward | wall time (min) | eval s/episode | commit |",
        "|---|---|---|---|---|---|",
    ]
    for r in runs:
        wall = f"{r['wall_s'] / 60:.1f}" if r.get("wall_s") else "not measured"
        wall += " †" if r.get("wall_time_note") else ""
        commit = ((r.get("git") or {}).get("commit") or "?")[:7]
        seed = f"{r['seed']} (re-evaluated*)" if r.get("first_eval") else str(r["seed"])
        lines.append(
            f"| {seed} | {r['pc_success']:.1f} | {r['avg_max_reward']:.3f} | {wall} | {r['eval_ep_s']:.2f} | {commit} |"
        )
    walls = [r["wall_s"] / 60 for r in runs if r.get("wall_s") and not r.get("wall_time_note")]  # † excluded
    lines.append(
        f"| **mean ± std**, {len(runs)} seed{'s' * (len(runs) != 1)} | {_ms([r['pc_success'] for r in runs])} | "
        f"{_ms([r['avg_max_reward'] for r in runs], 3)} | {_ms(walls)} | | |"
    )
    for r in runs:
        if r.get("wall_time_note"):
            lines += ["", f"† Seed {r['seed']}, wall time: {r['wall_time_note']}"]
        if r.get("first_eval"):
            fe, pc = r["first_eval"], r["first_eval"]["policy_config"]
            lines += [
                "",
                f"\\* Seed {r['seed']}: first evaluated with the sampler then in the config ({pc['solver']}-"
                f"{pc['num_inference_steps']}, w = {pc['guidance_scale']:g}: {fe['pc_success']:.1f} % success, "
                f"{fe['avg_max_reward']:.3f}), then again, unchanged checkpoint, with the current sampler "
                "(`EVAL_ONLY=1 bash examples/pusht_main.sh`).",
            ]
    lines += [
        "",
        f"Command: `{MAIN_JOB_COMMAND}` (S = {', '.join(str(r['seed']) for r in runs)}; recorded as "
        f"`{runs[0]['command']}`, flags that are the config's defaults now).",
        "",
    ]
    return lines


def eval_only_lines(ctx: Context) -> list[str]:
    """`<results>/main_job_eval/*.json`: the main job's own evaluation of a checkpoint trained elsewhere."""
    files = read_json_files(ctx.results / "main_job_eval")
    ctx.use(files)
    if not files:
        return []
    lines = [
        "The main job's evaluation alone (`EVAL_ONLY=1`), on checkpoints trained by another runner "
        "(`benchmarks/results/main_job_eval/`):",
        "",
        "| what | success % | avg max reward | env seeds | command |",
        "|---|---|---|---|---|",
    ]
    for r in files:
        lines.append(
            f"| {r['what']} | {r['pc_success']:.1f} | {r['avg_max_reward']:.3f} | {seed_range(_seeds(r))} | "
            f"`{r['command']}` |"
        )
    return [*lines, ""]


def _save_success_reward_panels(fig, axes, xlabel: str, plot: Path) -> None:
    """Titles, grid and legend of a (success %, avg max reward) pair of panels; write the PNG."""
    import matplotlib.pyplot as plt

    for ax, title in zip(axes, ("success %", "avg max reward"), strict=True):
        ax.set_xlabel(xlabel)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    plot.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(plot, dpi=100)
    plt.close(fig)


def learning_curve(ctx: Context, runs: list[dict], plot: Path) -> list[str]:
    curves = [r for r in runs if r.get("learning_curve")]
    if not curves:
        return []
    episodes = sorted({p["n_episodes"] for r in curves for p in r["learning_curve"]})
    seeds = range(EVAL_START_SEED, EVAL_START_SEED + max(episodes))  # evaluate_checkpoint's default start seed
    lines = [
        "### Learning curve",
        "",
        "Every saved checkpoint of the main job above (training seeds "
        f"{', '.join(str(r['seed']) for r in curves)}) rolled out with the saved sampler on "
        f"{'/'.join(map(str, episodes))} episodes, env seeds {seed_range(seeds)} (one cosine schedule, so an "
        "early checkpoint is not a shorter run's result). Training time: steps x the run's measured seconds per "
        "step. Rolled out in-process (`lerobot_tcfmp.benchmarking.pusht`, 50 envs at a time), so the last "
        "checkpoint's numbers differ from the lerobot-eval row above (10 envs at a time) by the sampling noise.",
        "",
        "| training seed | step | training min | success % | avg max reward |",
        "|---|---|---|---|---|",
    ]
    for r in curves:
        for pt in r["learning_curve"]:
            t = f"{pt['train_s'] / 60:.1f}" if pt.get("train_s") else "not measured"
            lines.append(f"| {r['seed']} | {pt['step']} | {t} | {pt['pc_success']:.0f} | {pt['avg_max_reward']:.3f} |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for r in curves:
        pts = [p for p in r["learning_curve"] if p.get("train_s")]
        xs = [p["train_s"] / 60 for p in pts]
        ax[0].plot(xs, [p["pc_success"] for p in pts], marker="o", label=f"seed {r['seed']}")
        ax[1].plot(xs, [p["avg_max_reward"] for p in pts], marker="o", label=f"seed {r['seed']}")
    _save_success_reward_panels(fig, ax, "training time (min, 2 CPU cores)", plot)
    return [*lines, "", f"![learning curve]({ctx.link(plot)})", ""]


@section(10, HEADING)
def main_job_section(ctx: Context) -> list[str]:
    recipe, runs, n_other = main_job_runs(ctx.results)
    ctx.use(runs)
    if not runs:
        return ["Not run yet: `python benchmarks/main_job.py --recipe R --seed S`.", ""]
    lines = main_job_table(recipe, runs)
    lines += eval_only_lines(ctx)
    lines += learning_curve(ctx, runs, ctx.results / "recipe" / "main_job_learning_curve.png")
    if n_other:
        lines += [
            f"The {n_other} other recipes with main-job result files are trials: "
            f"[{ctx.link(TRIALS_DOC)}]({ctx.link(TRIALS_DOC)}).",
            "",
        ]
    return lines


@headline(10)
def main_job_headline(ctx: Context) -> list[HeadlineRow]:
    _, runs, _ = main_job_runs(ctx.results)
    if not runs:
        return []
    success = _ms([r["pc_success"] for r in runs])
    reward = _ms([r["avg_max_reward"] for r in runs], 3)
    return [
        HeadlineRow(
            10,
            "PushT main job (state, CPU; TC-FMP, P4 instruction)",
            f"{success} % success, avg max reward {reward} ({len(runs)} training seeds)",
            f"{'/'.join(sorted({str(r['n_episodes']) for r in runs}))} episodes per seed, env seeds "
            f"{seed_range(s for r in runs for s in _seeds(r))}",
            MAIN_JOB_COMMAND,
            HEADING,
        )
    ]
