"""BENCHMARKS.md's Table I section: the PushT comparison (TC-FMP paper, Table I), from the result files of
`benchmarks/pusht_comparison.py`: one table per mode, training budget and settings (runs that differ from the
comparison's protocol, `comparison_protocol.py`, get tables of their own when they compare two methods or more;
a single method's other settings are a trial, named in one line), the differences behind the paper's claims,
the training settings, our numbers beside the paper's, and the return-by-prompt plot.

Per run (one result file = one method, mode and training seed) and per metric (avg max reward x 100,
success rate %), over its checkpoints: "mean of 5 best" = mean of the 5 highest checkpoint values (the
paper's Table I metric; every checkpoint if there are fewer than 5), "best" = the highest. Each metric
picks its own 5 best checkpoints. Across the seeds of a method: mean ± sample std (ddof = 1) and
min-max. Rollout time = eval wall time / episodes, averaged over checkpoints and seeds. Registered with
`report_sections` (rendered by `report.py`).
"""

from __future__ import annotations

import os
import statistics
from collections import Counter, defaultdict
from pathlib import Path

from comparison_protocol import differences, load_config
from report_sections import Context, HeadlineRow, headline, section, seed_range
from report_stats import (
    METHOD_LABELS,
    METHOD_ORDER,
    TOP_K,
    difference,
    fmt_difference,
    fmt_mean_std,
    fmt_seeds,
    fmt_set,
    fmt_spread,
    load_finished_runs,
    paper_numbers,
    ranking_lines,
    rerun_ranks,
    short_label,
    spread,
    top_k_mean,
    verdict,
)

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT
from lerobot_tcfmp.benchmarking.pusht import MODE_CONFIGS, PROMPTS

HEADING = "Table I: PushT comparison"
MODES = ("state", "image")
MODE_TITLES = {
    "state": "State-based PushT (16 keypoints + agent position; ours, not in the paper)",
    "image": "Image-based PushT (96 x 96 RGB + agent position; the paper's observation)",
}
NOT_IMPLEMENTED: set[str] = set()
TRIALS_DOC = REPO_ROOT / "docs" / "experiments" / "pusht_recipe_trials.md"
# TC-FMP paper, Table I (image-based PushT), as printed: method -> (avg return, max return (x 100), rollout time).
# Its P2 and P3 rows print an average above their maximum.
PAPER = paper_numbers()
PAPER_TABLE_I = {m: tuple(v) for m, v in PAPER["table_i"]["rows"].items()}
PAPER_PROTOCOL = PAPER["protocol"]
PAPER_DP_RETURN = PAPER_TABLE_I["diffusion"][0]
PLOT_METHODS = ("tcfmp_p1", "tcfmp_p2", "tcfmp_p3", "tcfmp_p4", "fmp", "sfp")
PLOT_LABELS = {"tcfmp_p1": "P1", "tcfmp_p2": "P2", "tcfmp_p3": "P3", "tcfmp_p4": "P4", "fmp": "FMP", "sfp": "SFP"}
# Differences the paper's claims rest on: more specific prompts (P2-P4 vs P1), text vs none, vs DP.
COMPARISONS = (
    ("tcfmp_p2", "tcfmp_p1"),
    ("tcfmp_p3", "tcfmp_p1"),
    ("tcfmp_p4", "tcfmp_p1"),
    ("tcfmp_p1", "fmp"),
    ("tcfmp_p4", "fmp"),
    ("tcfmp_p4", "sfp"),
    ("fmp", "diffusion"),
    ("tcfmp_p4", "diffusion"),
)


# ----------------------------------------------------------------------------------------------- loading
def load_results(results_dir: Path, include_quick: bool = False) -> list[dict]:
    """Finished PushT comparison results under `results_dir/pusht/<mode>/<method>/*.json`."""
    return load_finished_runs(results_dir / "pusht", "*/*/*.json", include_quick)


# ------------------------------------------------------------------------------------------------ numbers
def summarize_run(run: dict) -> dict:
    """Per-run numbers over the run's checkpoints (rewards x 100, success in %)."""
    rewards = [100.0 * c["avg_max_reward"] for c in run["checkpoints"]]
    success = [float(c["pc_success"]) for c in run["checkpoints"]]
    return {
        "reward_top5": top_k_mean(rewards),
        "reward_best": max(rewards),
        "success_top5": top_k_mean(success),
        "success_best": max(success),
        "rollout_s": statistics.fmean(c["eval_ep_s"] for c in run["checkpoints"]),
        "n_checkpoints": len(rewards),
        "episodes": run["checkpoints"][0]["n_episodes"],
    }


def aggregate(runs: list[dict]) -> dict:
    """Numbers of one (mode, method) cell across its runs (one per seed)."""
    per_run = [summarize_run(r) for r in runs]
    seeds = [r["seed"] for r in runs]
    out = {
        key: spread([s[key] for s in per_run], seeds)
        for key in ("reward_top5", "reward_best", "success_top5", "success_best", "rollout_s")
    }
    out["seeds"] = sorted({r["seed"] for r in runs})
    out["n_runs"] = len(runs)
    out["steps"] = sorted({r["steps"] for r in runs})
    out["n_checkpoints"] = sorted({s["n_checkpoints"] for s in per_run})
    out["episodes"] = sorted({s["episodes"] for r, s in zip(runs, per_run)})
    out["batch_size"] = sorted({r["batch_size"] for r in runs})
    out["samplers"] = sorted({sampler_description(r) for r in runs})
    out["quick"] = any(r.get("quick") for r in runs)
    out["episode_steps"] = sorted({r.get("eval", {}).get("max_episode_steps", 300) for r in runs})
    out["data_episodes"] = sorted({r.get("data", {}).get("episodes") for r in runs} - {None})
    out["eval_seeds"] = sorted({s for r in runs for c in r["checkpoints"] for s in c.get("seeds") or []})
    return out


def sampler_description(run: dict) -> str:
    cfg = run.get("policy_config", {})
    if cfg.get("type") == "diffusion":
        scheduler = cfg.get("noise_scheduler_type", "DDPM")
        steps = cfg.get("num_inference_steps") or cfg.get("num_train_timesteps")
        return f"{scheduler}-{steps}"
    if cfg.get("type") == "sfp":
        return (
            f"Euler, {cfg.get('n_action_steps')} x {cfg.get('integration_steps_per_action')} steps "
            f"(1 per streamed action), sigma0={cfg.get('sigma0')}, k={cfg.get('stabilization_gain')}"
        )
    if cfg.get("type") == "tcfmp":
        text = f"CFG w={cfg.get('guidance_scale')}" if cfg.get("use_text") else "no text"
        return f"{cfg.get('solver')} {cfg.get('num_inference_steps')} steps, {text}"
    return str(cfg.get("type", "?"))


def comparison_table(cells: dict[str, dict]) -> list[str]:
    """Pairwise differences behind the paper's claims, against the spread over training seeds."""
    rows = []
    for a, b in COMPARISONS:
        if a not in cells or b not in cells:
            continue
        r = difference(cells[a]["reward_top5"], cells[b]["reward_top5"])
        sc = difference(cells[a]["success_top5"], cells[b]["success_top5"])
        rb = difference(cells[a]["reward_best"], cells[b]["reward_best"])
        if r["diff"] is None:
            rows.append(f"| {METHOD_LABELS.get(a, a)} - {METHOD_LABELS.get(b, b)} | no seed in common | | | | | |")
            continue
        se = "" if r["se"] is None else f"{r['se']:.1f}"
        rows.append(
            f"| {METHOD_LABELS.get(a, a)} - {METHOD_LABELS.get(b, b)} | {fmt_seeds(r)} | {r['diff']:+.1f} | {se} | "
            f"{verdict(r)} | {fmt_difference(rb)} ({verdict(rb)}) | {fmt_difference(sc)} |"
        )
    if not rows:
        return []
    return [
        "",
        "Differences (first minus second; 'mean of 5 best' metrics, on the training seeds both methods have, "
        "means over those seeds; SE = standard error of the difference of the two seed means (Welch); 'higher' / "
        "'lower' where |difference| / SE exceeds Student's t at Welch's degrees of freedom (95 %, two-sided), else "
        "'within the spread'):",
        "",
        "| comparison | seeds | avg max reward x100 | SE | verdict | best checkpoint, avg max reward x100 ± SE | "
        "success % ± SE |",
        "|---|---|---|---|---|---|---|",
        *rows,
    ]


def episode_note(cell: dict) -> str:
    """Flags rollouts shorter than gym-pusht's 300-step episodes (only --quick runs use them)."""
    return "" if cell["episode_steps"] == [300] else f" ({fmt_set(cell['episode_steps'])}-step episodes)"


# ----------------------------------------------------------------------------------------------- markdown
def reproduce_command(runs: list[dict]) -> str:
    """A run's recorded command with its seed generalised to S (and without `--resume`, which only says how a
    stopped run was continued)."""
    cmd = [t for t in runs[0].get("command") or [] if t != "--resume"]
    for i, tok in enumerate(cmd):
        if tok == "--seed" and i + 1 < len(cmd):
            cmd[i + 1] = "S"
        elif tok.startswith("--seed="):
            cmd[i] = "--seed=S"
    return " ".join(_quote(t) for t in cmd)


def _quote(token: str) -> str:
    return f"'{token}'" if any(c in token for c in ' []"') else token


def evaluation_budget(run: dict) -> tuple[int, int]:
    """(checkpoints, rollouts per checkpoint) a run was evaluated with."""
    return len(run["checkpoints"]), int(run["checkpoints"][0]["n_episodes"])


def table_evaluation_budgets(runs: list[dict]) -> dict[int, tuple[int, int]]:
    """Per training step count, the evaluation budget most of its runs have (ties: the larger one)."""
    counts: dict[int, Counter] = defaultdict(Counter)
    for run in runs:
        counts[int(run["steps"])][evaluation_budget(run)] += 1
    return {steps: max(c, key=lambda b: (c[b], b[0] * b[1])) for steps, c in counts.items()}


def by_budget(by_method: dict[str, list[dict]], config: dict) -> dict[tuple[int, str], dict[str, list[dict]]]:
    """Split a mode's runs by training steps and by whether they follow the comparison's protocol
    (`comparison_protocol`, at their own step count): one table per group, keyed (steps, "" for the
    protocol's runs, else every difference of the group's runs, e.g. "lr: 0.0001, protocol 0.0014"), the
    largest budget first, the protocol's runs before the others. Within a group a method whose runs differ
    from each other gets one row per variant (keyed "method (differences)"), so runs with different settings
    are never averaged, and a seed counts once: its older reruns with the same settings are a variant of their
    own ("superseded rerun"). `--quick` smoke runs count as the protocol's (the table says they are smoke
    tests). PushT's protocol fixes no evaluation budget: at each step count the most common one (checkpoints x
    rollouts per checkpoint; ties: the larger) is the table's, and a run evaluated otherwise differs by it."""
    groups: dict[tuple[int, bool], dict[str, dict[str, list[dict]]]] = {}
    budgets = table_evaluation_budgets([run for runs in by_method.values() for run in runs])
    for method, runs in by_method.items():
        same: dict[tuple[int, str], list[dict]] = {}
        for run in runs:
            diffs = [] if run.get("quick") else differences(run, config, steps=run["steps"])
            budget, wanted = evaluation_budget(run), budgets[int(run["steps"])]
            if budget != wanted and not run.get("quick"):
                diffs.append(f"evaluation: {budget[0]} x {budget[1]}, table's {wanted[0]} x {wanted[1]}")
            diffs = "; ".join(diffs)
            same.setdefault((int(run["steps"]), diffs), []).append(run)
        for (steps, diffs), alike in same.items():
            for run, rank in zip(alike, rerun_ranks(alike)):
                label = "; ".join(d for d in (diffs, "superseded rerun" if rank else "") if d)
                variants = groups.setdefault((steps, bool(label)), {}).setdefault(method, {})
                variants.setdefault(label if rank < 2 else f"{label} {rank}", []).append(run)
    out: dict[tuple[int, str], dict[str, list[dict]]] = {}
    for steps, other in sorted(groups, key=lambda k: (-k[0], k[1])):
        rows: dict[str, list[dict]] = {}
        for method, variants in groups[(steps, other)].items():
            for diffs, runs in variants.items():
                plain = len(variants) == 1 and "superseded rerun" not in diffs
                rows[method if plain else f"{method} ({diffs})"] = runs
        every = dict.fromkeys(d for v in groups[(steps, other)].values() for diffs in v for d in diffs.split("; "))
        out[(steps, "; ".join(d for d in every if d))] = rows
    return out


def budget_title(steps: int, other: str, largest: int) -> str:
    early = " (early training)" if steps < largest else ""
    settings = f"; settings other than the comparison's ({other})" if other else ""
    return f", {steps} training steps{early}{settings}"


def mode_table(
    mode: str, by_method: dict[str, list[dict]], results_arg: str, title_suffix: str = "", other_settings: str = ""
) -> list[str]:
    """One comparison table with its notes; `other_settings`: how its runs differ from the protocol ("" = not)."""
    lines = [f"### {MODE_TITLES[mode]}{title_suffix}", ""]
    cells = {m: aggregate(runs) for m, runs in by_method.items()}
    if any(c["quick"] for c in cells.values()):
        lines += ["**Includes `--quick` smoke-test results (a few training steps): not a benchmark.**", ""]
    lines += [
        "| Method | seeds | steps | checkpoints x rollouts | avg max reward x100, mean of 5 best | "
        "avg max reward x100, best checkpoint | success %, mean of 5 best | success %, best checkpoint | "
        "rollout s / episode | sampler |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    methods = [m for m in METHOD_ORDER] + sorted(set(by_method) - set(METHOD_ORDER))
    few_checkpoints = False
    for method in methods:
        label = METHOD_LABELS.get(method, method)
        if method not in cells:
            status = "not implemented" if method in NOT_IMPLEMENTED else "not run"
            lines.append(f"| {label} | {status} | | | | | | | | |")
            continue
        c = cells[method]
        few_checkpoints |= min(c["n_checkpoints"]) < TOP_K
        lines.append(
            f"| {label} | {c['n_runs']} ({', '.join(str(s) for s in c['seeds'])}) | {fmt_set(c['steps'])} | "
            f"{fmt_set(c['n_checkpoints'])} x {fmt_set(c['episodes'])}{episode_note(c)} | "
            f"{fmt_spread(c['reward_top5'])} | "
            f"{fmt_spread(c['reward_best'])} | {fmt_spread(c['success_top5'])} | "
            f"{fmt_spread(c['success_best'])} | {fmt_spread(c['rollout_s'], 2)} | "
            f"{'; '.join(c['samplers'])} |"
        )
    lines += [
        "",
        "Cells: mean over training seeds ± sample std (min-max). Per seed, 'mean of 5 best' averages the "
        "5 highest of its evenly spaced checkpoints (each metric ranks the checkpoints itself) and 'best' "
        "is the highest; avg max reward = mean over rollouts of the episode's highest reward "
        "(coverage / 0.95, clipped to 1), success = coverage > 0.95. Every checkpoint of every method "
        f"is rolled out from the same gym-pusht seeds: {table_seeds(cells)}. Rollout time = eval wall time / "
        "episodes (10 envs stepped together, on the machine recorded in each result file).",
    ]
    if few_checkpoints:
        lines += [
            "",
            f"Some runs have fewer than {TOP_K} checkpoints: their 'mean of 5 best' is the mean of "
            "all their checkpoints.",
        ]
    lines += machines_note(by_method, methods)
    data = sorted({e for c in cells.values() for e in c["data_episodes"]})
    if data:
        lines += [
            "",
            "Training data: the PushT human demonstrations (pusht_cchi_v7_replay), "
            f"{fmt_set(data)} episodes (206 = all of them, as LeRobot trains; the Diffusion Policy "
            "paper used the first 90).",
        ]
    lines += comparison_table(cells)
    lines += settings_table(by_method, methods)
    lines += ["", "Reproduce:", "", "```bash"]
    flags = ""  # the table's budget (where every run shares it) as runner flags
    if mode == "state":
        budget = {
            key: sorted({v for c in cells.values() for v in c[field]})
            for key, field in (("STEPS", "steps"), ("CHECKPOINTS", "n_checkpoints"), ("EPISODES", "episodes"))
        }
        shared = {k: v[0] for k, v in budget.items() if len(v) == 1}
        prefix = "".join(f"{k}={v} " for k, v in shared.items())
        flags = "".join(f" --{k.lower()} {v}" for k, v in shared.items())
        if not other_settings:  # the sweep runs the protocol's settings only
            lines.append(f"{prefix}bash benchmarks/sweep.sh   # all methods x seeds 0 1 2, resumable")
    for method in methods:
        if method in by_method:
            cmd = reproduce_command(by_method[method])
            lr = (by_method[method][0].get("optimizer") or {}).get("lr")
            if other_settings and "--lr" not in cmd and lr is not None:
                cmd += f" --lr {lr:g}"  # recorded before the runners' default became the protocol's lr
            lines.append(f"{cmd}   # S = {', '.join(str(s) for s in cells[method]['seeds'])}")
        elif method not in NOT_IMPLEMENTED:
            lines.append(
                f"python benchmarks/pusht_comparison.py --method {method} --mode {mode} --seed S{flags}   # not run yet"
            )
    lines.append(f"python benchmarks/report.py --results {results_arg}")
    lines += ["```", ""]
    return lines


def table_seeds(cells: dict[str, dict]) -> str:
    """The env seed range of a table's rollouts (from the result files' per-checkpoint seeds)."""
    seeds = sorted({s for c in cells.values() for s in c["eval_seeds"]})
    if not cells:
        return "none yet (not run)"
    return seed_range(seeds) if seeds else "not recorded in the result files"


def _cpu(run: dict) -> str:
    return (run.get("machine") or {}).get("cpu_model") or "CPU not recorded"


def machines_note(by_method: dict[str, list[dict]], methods: list[str]) -> list[str]:
    """Which CPU each run ran on, when a table's runs come from more than one: rollout (and training) times are
    only comparable on one machine, and the table's time column averages whatever its seeds ran on."""
    if len({_cpu(r) for runs in by_method.values() for r in runs}) < 2:
        return []
    parts = []
    for method in methods:
        seeds_by_cpu: dict[str, list[int]] = {}
        for r in by_method.get(method, []):
            seeds_by_cpu.setdefault(_cpu(r), []).append(r["seed"])
        if seeds_by_cpu:
            where = "; ".join(
                f"{cpu} (seed{'s' if len(seeds) > 1 else ''} {', '.join(str(x) for x in sorted(seeds))})"
                for cpu, seeds in sorted(seeds_by_cpu.items())
            )
            parts.append(f"{METHOD_LABELS.get(method, method)}: {where}")
    return [
        "",
        "These runs ran on more than one machine, whose CPUs differ in speed: compare rollout times only between "
        "runs on the same CPU. " + ". ".join(parts) + ".",
    ]


def settings_table(by_method: dict[str, list[dict]], methods: list[str]) -> list[str]:
    """Training settings read from each run's checkpoint (optimiser presets differ between policies)."""
    rows = []
    for method in methods:
        groups: dict[tuple[str, ...], set[int]] = {}
        for r in by_method.get(method, []):
            recorded = groups.setdefault(_settings(r), set())
            if r.get("params"):
                recorded.add(int(r["params"]))
        for settings, params in sorted(groups.items()):
            count = "/".join(f"{n / 1e6:.2f} M" for n in sorted(params)) if params else "not recorded"
            rows.append(
                f"| {METHOD_LABELS.get(method, method)} | {settings[0]} | {count} | " + " | ".join(settings[1:]) + " |"
            )
    if not rows:
        return []
    return [
        "",
        "Training settings (from the checkpoints' config.json / train_config.json):",
        "",
        "| Method | network widths | parameters | batch | optimiser | lr | betas | weight decay | grad clip | "
        "scheduler | EMA | train data episodes | environment_state normalisation |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "Network widths: U-Net `down_dims` (TC-FMP, FMP, Diffusion Policy) or the MLP `hidden_dims` "
        "(SFP). Parameters: weights in the checkpoint's model.safetensors (the frozen text encoder is "
        "not in it); 'not recorded' only where no result file of the row has the count (added after the "
        "first runs).",
    ]


def _settings(run: dict) -> tuple[str, ...]:
    opt = run.get("optimizer") or {}
    sch = run.get("scheduler") or {}
    cfg = run.get("policy_config", {})
    scheduler = f"{sch.get('name') or sch.get('type', '?')}, {sch.get('num_warmup_steps', '?')} warm-up"
    widths = cfg.get("hidden_dims") if cfg.get("type") == "sfp" else cfg.get("down_dims")
    return (
        str(widths),
        str(run.get("batch_size")),
        str(opt.get("type")),
        str(opt.get("lr")),
        str(opt.get("betas")),
        str(opt.get("weight_decay")),
        str(opt.get("grad_clip_norm")),
        scheduler,
        "yes" if cfg.get("use_ema") else "no",
        str(run.get("data", {}).get("episodes")),
        str((cfg.get("normalization_mapping") or {}).get("ENV", "none: raw")),
    )


# ---------------------------------------------------------------------------------------------------- plot
def plot_returns(cells: dict[str, dict[str, dict]], path: Path) -> None:
    """Mean of 5 best avg max reward x100 (mean ± std over seeds) for P1-P4 and FMP; DP as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(MODES), figsize=(5.5 * len(MODES), 4.5), squeeze=False)
    for ax, mode in zip(axes[0], MODES):
        mode_cells = cells.get(mode, {})
        xs = range(len(PLOT_METHODS))
        means = [mode_cells[m]["reward_top5"]["mean"] if m in mode_cells else 0.0 for m in PLOT_METHODS]
        stds = [(mode_cells[m]["reward_top5"]["std"] or 0.0) if m in mode_cells else 0.0 for m in PLOT_METHODS]
        colors = ["tab:blue"] * 4 + ["tab:orange", "tab:purple"]
        ax.bar(xs, means, yerr=stds, capsize=4, color=colors)
        for x, m in zip(xs, PLOT_METHODS):  # one dot per training seed
            if m in mode_cells:
                values = mode_cells[m]["reward_top5"]["values"]
                ax.scatter([x] * len(values), values, color="black", s=12, zorder=3)
        for x, m in zip(xs, PLOT_METHODS):
            if m not in mode_cells:
                ax.text(x, 2, "not run", ha="center", va="bottom", rotation=90, fontsize=8)
        if "diffusion" in mode_cells:
            dp = mode_cells["diffusion"]["reward_top5"]["mean"]
            ax.axhline(dp, color="tab:green", linestyle="-", label=f"DP, ours ({dp:.1f})")
        ax.axhline(PAPER_DP_RETURN, color="tab:gray", linestyle="--", label=f"DP, paper image ({PAPER_DP_RETURN})")
        ax.set_xticks(list(xs), [PLOT_LABELS[m] for m in PLOT_METHODS])
        ax.set_ylim(0, 105)
        ax.set_ylabel("avg max reward x100, mean of 5 best checkpoints")
        title = mode + (" (ours, not in the paper)" if mode == "state" else "")
        if any(c["quick"] for c in mode_cells.values()):
            title += "\nincludes --quick smoke tests"
        ax.set_title(title if mode_cells else f"{title}: not run")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------- paper
def _paper_order(methods: list[str], column: int) -> list[str]:
    return sorted(methods, key=lambda m: -PAPER_TABLE_I[m][column])


def paper_beside(mode: str, cells: dict[str, dict]) -> list[str]:
    """Our protocol table of `mode` beside the paper's Table I: its numbers as printed, how its protocol and
    ours differ, and the pairs of methods the two rank the other way round (ours with the difference over the
    seeds both have and its verdict, `report_stats.verdict`)."""
    ran = [m for m in METHOD_ORDER if m in cells]
    if not ran:
        return []
    seeds = sorted({s for m in ran for s in cells[m]["seeds"]})
    checkpoints = sorted({n for m in ran for n in cells[m]["n_checkpoints"]})
    episodes = sorted({n for m in ran for n in cells[m]["episodes"]})
    steps = sorted({n for m in ran for n in cells[m]["steps"]})
    all_checkpoints = max(checkpoints) <= TOP_K
    lines = [
        "### Beside the paper's Table I",
        "",
        f"The TC-FMP paper's Table I (image-based PushT), as printed: avg / max return x 100 and rollout time; its "
        f"protocol: {PAPER_PROTOCOL}. Ours ({mode}-based PushT, {fmt_set(steps)} steps) differs:",
        "",
        "- observation: "
        + (
            "the state (16 keypoints + agent position), not the paper's images (the image table above is not run);"
            if mode == "state"
            else "images, as the paper;"
        ),
        f"- evaluation: {len(seeds)} training seeds x {fmt_set(checkpoints)} checkpoints x {fmt_set(episodes)} "
        "rollouts"
        + (
            f", so our 'mean of 5 best' is the mean of every checkpoint, the first (at {min(steps) // max(checkpoints)}"
            " steps) included, where the paper keeps the best 5 of 10;"
            if all_checkpoints
            else ";"
        ),
        "- return's scale: ours is the avg max reward x 100 defined above (per episode the highest of gym-pusht's "
        "reward, coverage / 0.95 clipped to 1, averaged over the rollouts); the paper's 'return' is quoted as "
        "printed and not checked to be the same quantity, so compare rankings rather than values;",
        "- rollout time: ours per episode on the run's CPU (2 cores), the paper's as printed (on its hardware): not "
        "comparable;",
        "- the paper's P2 and P3 rows print an average above their maximum, which one set of evaluations cannot "
        "give; they are quoted as printed.",
        "",
        "| Method | ours: avg max reward x100, mean of 5 best | ours: best checkpoint | paper: avg return | "
        "paper: max return | ours: rollout s / episode | paper: rollout time |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in METHOD_ORDER:
        avg, best, t = PAPER_TABLE_I[m]
        ours = (
            f"{fmt_spread(cells[m]['reward_top5'])} | {fmt_spread(cells[m]['reward_best'])}"
            if m in cells
            else "not run | not run"
        )
        rollout = fmt_spread(cells[m]["rollout_s"], 2) if m in cells else "not run"
        lines.append(f"| {METHOD_LABELS[m]} | {ours} | {avg:.1f} | {best:.1f} | {rollout} | {t} |")
    for column, key, name in ((0, "reward_top5", "avg (ours: mean of 5 best)"), (1, "reward_best", "max (ours: best)")):
        if len(ran) < 2:
            break
        paper = {m: PAPER_TABLE_I[m][column] for m in ran}
        lines += ["", ranking_lines(paper, {m: cells[m][key] for m in ran}, f"Order by {name}, the methods both have")]
    return [*lines, ""]


# ------------------------------------------------------------------------------------------------ section
def protocol_table(runs: list[dict], mode: str = "state") -> tuple[int, dict[str, list[dict]]] | None:
    """(steps, method -> runs) of the protocol's runs at the largest budget that has them, or None."""
    grouped: dict[str, list[dict]] = {}
    for run in runs:
        if run["mode"] == mode:
            grouped.setdefault(run["method"], []).append(run)
    budgets = by_budget(grouped, load_config(MODE_CONFIGS[mode]))
    return next(((steps, methods) for (steps, other), methods in budgets.items() if not other), None)


def comparison_sections(runs: list[dict], results_arg: str, plot: Path, out: Path) -> list[str]:
    """Markdown lines of the PushT comparison: the tables of every mode and budget, our numbers beside the
    paper's, then the plot (written to `plot`, linked relative to `out`). A group of runs with settings other
    than the protocol's gets a table when it holds two methods or more; one method's is a trial, named in one
    line."""
    grouped: dict[str, dict[str, list[dict]]] = {}
    for run in runs:
        grouped.setdefault(run["mode"], {}).setdefault(run["method"], []).append(run)
    lines = [
        "Each method trains on the same data with the same steps, batch size, peak learning rate (the mode "
        "config's) and seeds, Diffusion Policy with its `observation.environment_state` min/max-normalised "
        "(`benchmarks/comparison_protocol.py`; runs with other settings are in tables of their own, titled by "
        "what differs); every checkpoint is evaluated in gym-pusht through LeRobot's eval code "
        "(`benchmarks/pusht_comparison.py`) on the test range of env seeds (each table names it). The protocol's "
        "budget is the mode config's, the same for every method; the state config's recipe was chosen by main-job "
        "trials evaluated on this same test range (docs/experiments/pusht_recipe_trials.md). Prompts: "
        + "; ".join(f'{METHOD_LABELS[m].split(", ")[1]} "{p}"' for m, p in PROMPTS.items())
        + ".",
        "",
    ]
    plotted: dict[str, dict[str, list[dict]]] = {}
    beside: list[str] = []
    trials: list[str] = []
    for mode in MODES:
        budgets = by_budget(grouped.get(mode, {}), load_config(MODE_CONFIGS[mode]))
        if not budgets:
            lines += mode_table(mode, {}, results_arg)
        largest = max((steps for steps, _ in budgets), default=0)
        for (steps, other), methods in budgets.items():
            if other and len({r["method"] for rs in methods.values() for r in rs}) < 2:
                for label, rs in methods.items():
                    seeds = ", ".join(str(s) for s in sorted({r["seed"] for r in rs}))
                    trials.append(f"{mode} {label} at {steps} steps ({other}; seeds {seeds})")
                continue
            lines += mode_table(mode, methods, results_arg, budget_title(steps, other, largest), other)
        if budgets:  # the plot shows the protocol's runs at the largest budget that has them
            protocol = [methods for (_, other), methods in budgets.items() if not other]
            plotted[mode] = protocol[0] if protocol else next(iter(budgets.values()))
            if protocol:
                beside += paper_beside(mode, {m: aggregate(r) for m, r in protocol[0].items()})
    if trials:
        doc = Path(os.path.relpath(TRIALS_DOC, out.parent)).as_posix()
        lines += [
            "Runs of a single method with settings other than the protocol's (trials, in no table here): "
            + "; ".join(trials)
            + f". Those of commit d794f7a are tabulated in [{doc}]({doc}).",
            "",
        ]
    lines += beside
    cells = {mode: {m: aggregate(r) for m, r in methods.items()} for mode, methods in plotted.items()}
    plot_returns(cells, plot)
    lines += [
        "### Return by prompt",
        "",
        f"![avg max reward by prompt]({Path(os.path.relpath(plot, out.parent)).as_posix()})",
        "",
        "Bars: mean of 5 best checkpoints, mean ± std over seeds; dots: the seeds; lines: Diffusion Policy.",
        "",
    ]
    return lines


@section(20, HEADING)
def table_one_section(ctx: Context) -> list[str]:
    runs = load_results(ctx.results, ctx.include_quick)
    ctx.use(runs)
    return comparison_sections(runs, ctx.results_arg, ctx.plot or ctx.results / "return_by_prompt.png", ctx.out)


HEADLINE_METHODS = ("tcfmp_p1", "tcfmp_p4", "fmp", "sfp", "diffusion")


@headline(20)
def table_one_headline(ctx: Context) -> list[HeadlineRow]:
    found = protocol_table(load_results(ctx.results))
    if found is None:
        return []
    steps, methods = found
    cells = {m: aggregate(r) for m, r in methods.items() if m in HEADLINE_METHODS}
    if not cells:
        return []
    parts = []
    for m in HEADLINE_METHODS:
        if m in cells:
            s = cells[m]["success_best"]
            parts.append(f"{short_label(m) if m != 'diffusion' else 'Diffusion Policy'} {fmt_mean_std(s)}")
    seeds = sorted({n for c in cells.values() for n in [c["n_runs"]]})
    checkpoints = sorted({n for c in cells.values() for n in c["n_checkpoints"]})
    episodes = sorted({n for c in cells.values() for n in c["episodes"]})
    return [
        HeadlineRow(
            20,
            f"Table I, state PushT, {steps} steps",
            "best-checkpoint success %, TC-FMP " + ", ".join(parts) + f" ({fmt_set(seeds)} training seeds each)",
            f"{fmt_set(checkpoints)} checkpoints x {fmt_set(episodes)} episodes per seed, env seeds "
            f"{table_seeds(cells)}",
            f"STEPS={steps} CHECKPOINTS={fmt_set(checkpoints)} EPISODES={fmt_set(episodes)} bash benchmarks/sweep.sh",
            HEADING,
        )
    ]
