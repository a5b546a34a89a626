"""BENCHMARKS.md sections of the PushT recipe work (state mode, CPU), from committed result files.

Reads `<results>/recipe/`:
- `main_job/<recipe>/seed<S>.json` (benchmarks/main_job.py): the README's main job per recipe and
  training seed, and the learning curve where it was recorded;
- `sampler_select/<recipe>/seed<S>.json` (benchmarks/sampler_sweep.py --start-seed 200000): the sampler
  choice on evaluation seeds disjoint from the reported ones;
- `sampler/<recipe>/seed<S>.json` (benchmarks/sampler_sweep.py): success against velocity evaluations
  per solver, on that recipe's checkpoints;
- `time_to_success/<recipe>/seed<S>[_<label>].json` (benchmarks/time_to_success.py): steps to success with
  a longer episode limit, and the agent's motion against the demonstrations';
- `heldout/*.json` (tcfmp-train's `loss_curve.json` with `--dataset.eval_split`): train vs held-out loss;
- `<results>/pusht_data_check.json` (benchmarks/pusht_data_check.py).

Called by report.py; `python benchmarks/report_recipe.py` prints the sections alone.
"""

from __future__ import annotations

import json
import logging
import os
import statistics
import sys
from pathlib import Path

from lerobot_tcfmp.benchmarking.pusht import MODE_CONFIGS

logger = logging.getLogger(__name__)

SOLVER_LABELS = {
    "euler": "Euler",
    "heun": "Heun (paper)",
    "heun_final_euler": "Heun, final step Euler",
    "midpoint": "midpoint",
}


def _load_dir(path: Path) -> list[dict]:
    out = []
    for f in sorted(path.glob("*.json")):
        if f.name.startswith("."):
            continue
        try:
            data = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as err:
            logger.warning("Skipping unreadable %s: %s", f, err)
            continue
        data["_path"] = str(f)
        out.append(data)
    return out


def _ms(values: list[float], digits: int = 1, scale: float = 1.0, mark_single: bool = True) -> str:
    vals = [v * scale for v in values]
    if not vals:
        return "not measured"
    if len(vals) == 1:
        return f"{vals[0]:.{digits}f}" + (" (1 seed)" if mark_single else "")
    return f"{statistics.mean(vals):.{digits}f} ± {statistics.stdev(vals):.{digits}f}"


def _recipe_line(run: dict) -> str:
    cfg, tc = run["policy_config"], run["train_config"]
    return (
        f"U-Net widths {cfg['down_dims']}, {tc['steps']} steps at batch {tc['batch_size']}, AdamW lr "
        f"{cfg['optimizer_lr']:g} ({cfg['scheduler_warmup_steps']} warm-up steps, then cosine decay to 0), EMA "
        f"{'on' if cfg.get('use_ema') else 'off'}, sampling {cfg['solver']}-{cfg['num_inference_steps']}, "
        f"w = {cfg['guidance_scale']:g}, H_a = {cfg['n_action_steps']}"
    )


def main_job_section(by_recipe: dict[str, list[dict]], default_recipe: str | None) -> list[str]:
    lines = ["## PushT main job (state, CPU): the README's `bash examples/pusht_main.sh`", ""]
    if not by_recipe:
        return lines + ["Not run yet.", ""]
    any_run = next(iter(by_recipe.values()))[0]
    lines += [
        f"Each row: one run of the main job (`configs/pusht_state_cpu.json`, instruction "
        f'"{any_run["policy_config"].get("instruction")}", the recipe\'s flags through TRAIN_FLAGS), evaluated '
        f"by lerobot-eval on {any_run['n_episodes']} episodes seeded {any_run['eval_start_seed']}...; recorded by "
        "`python benchmarks/main_job.py --recipe R --seed S [--train-flags ...]`. Wall time: the whole job "
        "(conversion, training, evaluation) on the 2 cores.",
        "",
        "| recipe | training seed | success % | avg max reward | wall time (min) | eval s/episode | commit |",
        "|---|---|---|---|---|---|---|",
    ]
    for recipe, runs in sorted(by_recipe.items()):
        for r in sorted(runs, key=lambda r: r["seed"]):
            wall = f"{r['wall_s'] / 60:.1f}" if r.get("wall_s") else "not measured"
            wall += " †" if r.get("wall_time_note") else ""
            commit = (r.get("git") or {}).get("commit") or "?"
            seed = f"{r['seed']} (re-evaluated*)" if r.get("first_eval") else str(r["seed"])
            lines.append(
                f"| {recipe} | {seed} | {r['pc_success']:.1f} | {r['avg_max_reward']:.3f} | {wall} | "
                f"{r['eval_ep_s']:.2f} | {commit[:7]} |"
            )
        walls = [r["wall_s"] / 60 for r in runs if r.get("wall_s") and not r.get("wall_time_note")]  # † excluded
        lines.append(
            f"| **{recipe}**, mean ± std | {len(runs)} seeds | {_ms([r['pc_success'] for r in runs])} | "
            f"{_ms([r['avg_max_reward'] for r in runs], 3)} | {_ms(walls)} | | |"
        )
    for r in (r for runs in by_recipe.values() for r in runs if r.get("wall_time_note")):
        lines += ["", f"† Seed {r['seed']} of `{r['recipe']}`, wall time: {r['wall_time_note']}"]
    reevaluated = [r for runs in by_recipe.values() for r in runs if r.get("first_eval")]
    for r in reevaluated:
        fe = r["first_eval"]
        pc = fe["policy_config"]
        lines += [
            "",
            f"\\* Seed {r['seed']} of `{r['recipe']}`: trained and first evaluated in one run of the "
            "main job "
            f"({r['wall_s'] / 60:.1f} min) with the sampler then in the config ({pc['solver']}-"
            f"{pc['num_inference_steps']}, w = {pc['guidance_scale']:g}: {fe['pc_success']:.1f} % success, "
            f"{fe['avg_max_reward']:.3f}); its checkpoint was then evaluated again, unchanged, with the current "
            f"sampler by `EVAL_ONLY=1 bash examples/pusht_main.sh` (the sampler does not enter training).",
        ]
    lines += ["", "Recipes:"]
    for recipe, runs in sorted(by_recipe.items()):
        mark = " (**the default** of `configs/pusht_state_cpu.json`)" if recipe == default_recipe else ""
        lines.append(f"- `{recipe}`{mark}: {_recipe_line(runs[0])}; `{runs[0]['command']}`.")
    lines.append("")
    return lines


def sampler_cells(sweeps: list[dict], other_action_steps: bool = False) -> dict[tuple, list[dict]]:
    """(solver, evaluations, w) -> entries over seeds, for the saved H_a (or, with `other_action_steps`,
    (solver, evaluations, w, H_a) for the entries evaluated with another H_a)."""
    cells: dict[tuple, list[dict]] = {}
    for sweep in sweeps:
        saved_ha = sweep["policy_config"]["n_action_steps"]
        saved_t = sweep["policy_config"].get("noise_temperature", 1.0)
        for e in sweep["entries"].values():
            ha = e.get("n_action_steps", saved_ha)
            if (ha != saved_ha) != other_action_steps or e.get("noise_temperature", saved_t) != saved_t:
                continue  # other initial-noise temperatures: temperature_section
            key = (e["solver"], e["velocity_evaluations"], e["guidance_scale"])
            cells.setdefault((*key, ha) if other_action_steps else key, []).append(
                {**e, "train_seed": sweep["train_seed"]}
            )
    return cells


def sampler_section(recipe: str, sweeps: list[dict], plot: Path | None, md_dir: Path) -> list[str]:
    lines = [f"## Sampler: success against velocity evaluations per chunk (recipe `{recipe}`)", ""]
    if not sweeps:
        return lines + ["Not run yet.", ""]
    cells = sampler_cells(sweeps)
    seeds = sorted({s["train_seed"] for s in sweeps})
    episodes = sorted({s["episodes"] for s in sweeps})
    lines += [
        f"Evaluation only: the last checkpoints of the `{recipe}` main jobs (training seeds {seeds}), each "
        "rolled out on "
        f"{'/'.join(map(str, episodes))} episodes (seeds 100000...) per sampler, the saved config with only "
        "`solver`, `num_inference_steps` and `guidance_scale` replaced (`benchmarks/sampler_sweep.py`). "
        "Cost = velocity evaluations per 8-action chunk (= network passes; with CFG w != 1 each pass has "
        "batch 2B). Cells: success % / avg max reward, mean ± std over the training seeds.",
        "",
    ]

    def cell(es: list[dict]) -> str:
        extra = f", {len(es)} seed{'s' if len(es) > 1 else ''}" if len(es) != len(seeds) else ""
        return (
            f"{_ms([e['pc_success'] for e in es], 0, mark_single=False)} / "
            f"{_ms([e['avg_max_reward'] for e in es], 3, mark_single=False)}{extra}"
        )

    for w in sorted({k[2] for k in cells}):
        solvers = [s for s in SOLVER_LABELS if any(k[0] == s and k[2] == w for k in cells)]
        if len(solvers) < 2:
            continue  # a single solver at this w is shown in the guidance table below
        costs = sorted({k[1] for k in cells if k[2] == w})
        lines += [
            f"Solvers at w = {w:g} (cell: success % / avg max reward; steps = evaluations for Euler, "
            "evaluations / 2 for Heun and midpoint, (evaluations + 1) / 2 for Heun with a final Euler step):",
            "",
            "| evaluations | " + " | ".join(SOLVER_LABELS[s] for s in solvers) + " |",
            "|---|" + "---|" * len(solvers),
        ]
        for c in costs:
            lines.append(
                f"| {c} | " + " | ".join(cell(cells[(s, c, w)]) if (s, c, w) in cells else "" for s in solvers) + " |"
            )
        lines.append("")
    by_sampler: dict[tuple[str, int], dict[float, list[dict]]] = {}
    for (s, c, w), es in cells.items():
        by_sampler.setdefault((s, c), {})[w] = es
    guided = {k: v for k, v in by_sampler.items() if len(v) >= 2}
    if guided:
        ws = sorted({w for v in guided.values() for w in v})
        lines += [
            "Guidance scale w (the same checkpoints; w = 1 is no guidance, one pass of batch B per "
            "evaluation; w != 1 one batched pass of 2B):",
            "",
            "| sampler | " + " | ".join(f"w = {w:g}" for w in ws) + " |",
            "|---|" + "---|" * len(ws),
        ]
        for (s, c), per_w in sorted(guided.items()):
            label = f"{SOLVER_LABELS[s]}, {c} evaluations"
            lines.append(f"| {label} | " + " | ".join(cell(per_w[w]) if w in per_w else "" for w in ws) + " |")
        lines.append("")
    other = sampler_cells(sweeps, other_action_steps=True)
    if other:
        lines += [
            "Executed actions per chunk H_a (evaluation only; the chunk is the same, fewer of its actions "
            "run before re-planning):",
            "",
            "| solver | evaluations | w | H_a | success % | avg max reward | seeds |",
            "|---|---|---|---|---|---|---|",
        ]
        for (s, c, w, ha), es in sorted(other.items()):
            lines.append(
                f"| {SOLVER_LABELS[s]} | {c} | {w:g} | {ha} | "
                f"{_ms([e['pc_success'] for e in es], 0, mark_single=False)} | "
                f"{_ms([e['avg_max_reward'] for e in es], 3, mark_single=False)} | {len(es)} |"
            )
        lines.append("")
    if plot is not None:
        _plot_sampler(cells, plot)
        lines += [f"![success vs evaluations]({os.path.relpath(plot, md_dir)})", ""]
    return lines


def selection_section(recipe: str, sweeps: list[dict]) -> list[str]:
    """The sampler choice made on evaluation seeds disjoint from the reported ones (start seed != 100000)."""
    lines = [f"## Sampler choice on held-out evaluation seeds (recipe `{recipe}`)", ""]
    starts = sorted({s["start_seed"] for s in sweeps})
    seeds = sorted({s["train_seed"] for s in sweeps})
    lines += [
        f"The same checkpoints (training seeds {seeds}) on "
        f"{'/'.join(str(s) for s in sorted({s['episodes'] for s in sweeps}))} "
        f"episodes from seed {'/'.join(map(str, starts))} on, never used for the tables above, so that the chosen "
        "sampler is not fitted to the seeds it is reported on (`benchmarks/sampler_sweep.py --start-seed`). "
        "Cells: success % / avg max reward, mean ± std over the training seeds, best first.",
        "",
        "| sampler | evaluations | w | success % | avg max reward | seeds |",
        "|---|---|---|---|---|---|",
    ]
    cells = sampler_cells(sweeps)
    ranked = sorted(cells.items(), key=lambda kv: -sum(e["pc_success"] for e in kv[1]) / len(kv[1]))
    for (solver, evaluations, w), es in ranked:
        lines.append(
            f"| {SOLVER_LABELS[solver]} | {evaluations} | {w:g} | "
            f"{_ms([e['pc_success'] for e in es], 1, mark_single=False)} | "
            f"{_ms([e['avg_max_reward'] for e in es], 3, mark_single=False)} | {len(es)} |"
        )
    return lines + [""]


def temperature_section(recipe: str, sweeps: list[dict]) -> list[str]:
    """Initial-noise temperature (evaluation only): success against the standard deviation of the noise the
    ODE starts from, per sampler and evaluation-seed range; empty when no sweep varied it."""
    rows: dict[tuple, list[dict]] = {}
    for sweep in sweeps:
        saved_t = sweep["policy_config"].get("noise_temperature", 1.0)
        for e in sweep["entries"].values():
            if (
                "noise_temperature" not in e
                or e.get("n_action_steps", sweep["policy_config"]["n_action_steps"])
                != (sweep["policy_config"]["n_action_steps"])
            ):
                continue
            key = (sweep["start_seed"], e["solver"], e["velocity_evaluations"], e["guidance_scale"])
            rows.setdefault((*key, e["noise_temperature"], e["noise_temperature"] == saved_t), []).append(e)
    varied = {k[:4] for k in rows if not k[5]}
    if not varied:
        return []
    lines = [
        f"## Initial-noise temperature (recipe `{recipe}`)",
        "",
        "Evaluation only: the ODE starts from noise of standard deviation T instead of 1 "
        "(`benchmarks/sampler_sweep.py --noise-temperatures`; T = 0 integrates from the origin, a deterministic "
        "policy). Cells: mean ± std over the training seeds' checkpoints.",
        "",
        "| evaluation seeds from | sampler | evaluations | w | T | success % | avg max reward | seeds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k in sorted(rows, key=lambda k: (k[0], k[1], k[2], k[3], -k[4])):
        if k[:4] not in varied:
            continue
        es = rows[k]
        lines.append(
            f"| {k[0]} | {SOLVER_LABELS[k[1]]} | {k[2]} | {k[3]:g} | {k[4]:g}{' (saved)' if k[5] else ''} | "
            f"{_ms([e['pc_success'] for e in es], 1, mark_single=False)} | "
            f"{_ms([e['avg_max_reward'] for e in es], 3, mark_single=False)} | {len(es)} |"
        )
    return lines + [""]


def _plot_sampler(cells, plot: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (matplotlib.ticker.ScalarFormatter below)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for w in sorted({k[2] for k in cells}):
        for s in SOLVER_LABELS:
            pts = sorted(((c, es) for (sv, c, ww), es in cells.items() if sv == s and ww == w), key=lambda p: p[0])
            if len(pts) < 2:
                continue  # single points (guidance variants) are in the tables
            xs = [c for c, _ in pts]
            for ax, key, scale in ((axes[0], "pc_success", 1), (axes[1], "avg_max_reward", 1)):
                means = [statistics.mean(e[key] * scale for e in es) for _, es in pts]
                errs = [statistics.stdev([e[key] * scale for e in es]) if len(es) > 1 else 0 for _, es in pts]
                ax.errorbar(
                    xs,
                    means,
                    yerr=errs,
                    marker="o",
                    capsize=3,
                    label=f"{SOLVER_LABELS[s]}" + (f", w={w:g}" if len({k[2] for k in cells}) > 1 else ""),
                )
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xticks([1, 2, 3, 5, 10, 20, 40])
        ax.get_xaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
    _save_success_reward_panels(fig, axes, "velocity evaluations per chunk", plot)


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


def learning_curve_section(runs: list[dict], plot: Path | None, md_dir: Path) -> list[str]:
    curves = [r for r in runs if r.get("learning_curve")]
    lines = ["## Learning curve (main job)", ""]
    if not curves:
        return lines + ["Not run yet.", ""]
    lines += [
        "Every saved checkpoint of the main job rolled out with the saved sampler (one cosine schedule, so an "
        "early checkpoint is not a shorter run's result). Training time: steps x the run's measured seconds "
        "per step. Rolled out in-process (`lerobot_tcfmp.benchmarking.pusht`, 50 envs at a time), so the last "
        "checkpoint's numbers differ from the main job's lerobot-eval run (10 envs at a time) by the "
        "sampling noise alone.",
        "",
        "| recipe | training seed | step | training min | success % | avg max reward |",
        "|---|---|---|---|---|---|",
    ]
    for r in curves:
        for pt in r["learning_curve"]:
            t = f"{pt['train_s'] / 60:.1f}" if pt.get("train_s") else "not measured"
            lines.append(
                f"| {r.get('recipe', '')} | {r['seed']} | {pt['step']} | {t} | {pt['pc_success']:.0f} | "
                f"{pt['avg_max_reward']:.3f} |"
            )
    lines.append("")
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        for r in curves:
            pts = [p for p in r["learning_curve"] if p.get("train_s")]
            xs = [p["train_s"] / 60 for p in pts]
            label = f"{r.get('recipe', '')} seed {r['seed']}"
            ax[0].plot(xs, [p["pc_success"] for p in pts], marker="o", label=label)
            ax[1].plot(xs, [p["avg_max_reward"] for p in pts], marker="o", label=label)
        _save_success_reward_panels(fig, ax, "training time (min, 2 CPU cores)", plot)
        lines += [f"![learning curve]({os.path.relpath(plot, md_dir)})", ""]
    return lines


def heldout_section(curves: list[dict]) -> list[str]:
    lines = ["## Training vs held-out loss", ""]
    if not curves:
        return lines + ["Not run yet.", ""]
    for c in curves:
        lines += [
            f"`{Path(c['_path']).name}`: {c.get('label', '')} {c['train_episodes']} training episodes, "
            f"{c['eval_episodes']} held out (LeRobot's `--dataset.eval_split`: the last episodes), "
            f"{c['windows_each']} windows each, same noise and times for both.",
            "",
            "| step | train loss | held-out loss | ratio |",
            "|---|---|---|---|",
        ]
        for p in c["points"]:
            lines.append(
                f"| {p['step']} | {p['train_loss']:.4f} | {p['eval_loss']:.4f} | "
                f"{p['eval_loss'] / p['train_loss']:.2f} |"
            )
        lines.append("")
    return lines


def _milestone_steps(run: dict) -> str:
    """Median first step at reward 0.5, at 0.9 and at success (over the episodes that got there)."""
    steps = [run["reward_milestones"][m]["step_median"] for m in ("0.5", "0.9")] + [run["success_step_median"]]
    return " / ".join("-" if s is None else f"{s:.0f}" for s in steps)


def time_to_success_section(runs: list[dict]) -> list[str]:
    """Success within 200 / 300 / ... steps of the main job's checkpoints, and motion against the demos."""
    if not runs:
        return []
    limits = sorted({int(k) for r in runs for k in r["pc_success_within"]})
    lines = [
        "## Why episodes fail: time to success",
        "",
        "The main job's last checkpoints rolled out with a longer episode limit "
        f"({', '.join(sorted({str(r['episode_length']) for r in runs}))} steps instead of gym-pusht's "
        f"{runs[0]['standard_episode_length']}; `benchmarks/time_to_success.py`), saved sampler unless a label "
        "says otherwise, episodes seeded from "
        f"{runs[0]['start_seed']}: the share of episodes whose block covers the goal (> 95 %) within L steps, the "
        "median step at which the reward (coverage / 0.95) first reaches 0.5, 0.9 and success, the mean "
        "distance from the agent to its commanded target (lead, px) "
        "and the agent's mean speed (px per step). The within-300 column is the standard success rate, measured "
        "again (another draw of the sampler's noise than the main job's lerobot-eval).",
        "",
        "| recipe | training seed | "
        + " | ".join(f"success % within {lim}" for lim in limits)
        + " | median steps to reward 0.5 / 0.9 / success | lead px | speed px/step |",
        "|---|---|" + "---|" * (len(limits) + 3),
    ]
    by_recipe: dict[str, list[dict]] = {}
    for r in sorted(runs, key=lambda r: (r["recipe"], r.get("label", ""), r["seed"])):
        name = r["recipe"] + (f" ({r['label']})" if r.get("label") else "")
        by_recipe.setdefault(name, []).append(r)
        within = [f"{r['pc_success_within'].get(str(lim), float('nan')):.0f}" for lim in limits]
        lines.append(
            f"| {name} | {r['seed']} | " + " | ".join(within) + f" | {_milestone_steps(r)} | "
            f"{r['lead_mean']:.1f} | {r['speed_mean']:.2f} |"
        )
    for name, rs in by_recipe.items():
        if len(rs) > 1:
            within = [_ms([r["pc_success_within"][str(lim)] for r in rs], 0) for lim in limits]
            med = (
                " / ".join(
                    _ms([r["reward_milestones"][m]["step_median"] for r in rs], 0, mark_single=False)
                    for m in ("0.5", "0.9")
                )
                + " / "
                + _ms([r["success_step_median"] for r in rs], 0)
            )
            lines.append(
                f"| **{name}**, mean ± std | {len(rs)} seeds | " + " | ".join(within) + f" | {med} | "
                f"{_ms([r['lead_mean'] for r in rs])} | {_ms([r['speed_mean'] for r in rs], 2)} |"
            )
    d = runs[0]["demos"]
    text = (
        f"The {d['episodes']} demonstrations: median length {d['length_median']:.0f} steps (90th percentile "
        f"{d['length_p90']:.0f}, longest {d['length_max']}), lead {d['lead_mean']:.1f} px, speed "
        f"{d['speed_mean']:.2f} px/step"
    )
    if "reward_milestones" in d:
        m = d["reward_milestones"]
        text += (
            "; their own stored states (the env put into each) reach reward 0.5 / 0.9 in "
            f"{m['0.5']['pc_reached']:.0f} / {m['0.9']['pc_reached']:.0f} % of the episodes, at median frame "
            + " / ".join("-" if m[k]["step_median"] is None else f"{m[k]['step_median']:.0f}" for k in ("0.5", "0.9"))
            + f", and the success coverage in {m['success']['pc_reached']:.0f} %"
        )
    lines += ["", text + ".", ""]
    return lines


def data_check_section(path: Path) -> list[str]:
    lines = ["## Do evaluation observations match the training data?", ""]
    if not path.is_file():
        return lines + ["Not run yet.", ""]
    d = json.loads(path.read_text())
    cv, ap, sc = d["converter_vs_env"], d["action_pairing"], d["start_coverage"]
    lines += [
        "`python benchmarks/pusht_data_check.py` (`benchmarks/results/pusht_data_check.json`):",
        "",
        f"- Converted dataset vs gym-pusht's own observation in the stored state, {cv['frames']} frames: largest "
        f"difference {cv['max_abs_diff_agent_pos_px']:.2g} px (agent position), "
        f"{cv['max_abs_diff_keypoints_px']:.2g} px "
        f"(16 keypoints), actions {cv['max_abs_diff_action_px']:.2g} px against the zarr.",
        f"- Action pairing, {ap['transitions']} transitions of {ap['episodes']} episodes: gym-pusht stepped from "
        "stored state t with action t + k, agent-position error against stored state t + 1 (median px): "
        + ", ".join(
            f"k = {k}: {v['median_agent_error_px']:.2f}" for k, v in ap["by_shift"].items() if k != "hold_position"
        )
        + f"; holding position {ap['by_shift']['hold_position']['median_agent_error_px']:.2f}. Best k = "
        f"{ap['best_shift']}: action t is the command given at observation t, as in `lerobot/pusht`.",
        f"- Start states of evaluation seeds {sc['eval_seeds'][0]}-{sc['eval_seeds'][1]} after MIN_MAX normalisation "
        f"with the dataset's stats: {100 * sc['eval_share_outside_unit_box']:.2f} % of values outside [-1, 1] "
        f"(largest |x| {sc['eval_max_abs_normalised']:.3f}); distance to the nearest of the {sc['demo_starts']} "
        f"demonstration starts median {sc['nn_dist_eval_start_to_demo_start']['median']:.2f} (p90 "
        f"{sc['nn_dist_eval_start_to_demo_start']['p90']:.2f}) against "
        f"{sc['nn_dist_demo_start_to_other_demo_start']['median']:.2f} (p90 "
        f"{sc['nn_dist_demo_start_to_other_demo_start']['p90']:.2f}) between the demonstrations' own starts: the "
        "evaluation starts are as well covered as the demonstrations cover each other.",
    ]
    if "demo_goal_coverage" in d:
        g = d["demo_goal_coverage"]
        q = g["max_coverage_quantiles"]
        lines.append(
            f"- How close the {g['episodes']} demonstrations get to the goal (gym-pusht's coverage at every stored "
            f"state): the largest coverage per episode has median {q['0.5']:.3f} (10th-90th percentile "
            f"{q['0.1']:.3f}-{q['0.9']:.3f}, best {q['1.0']:.3f}); {100 * g['share_reaching_threshold']:.0f} % of "
            f"them reach the success rule's {g['success_threshold']:.2f}, {100 * g['share_above_0.9']:.0f} % exceed "
            "0.90. One step past the data (the last stored action applied to the last stored state) the median "
            f"coverage is {g['after_last_action_coverage_median']:.3f} and "
            f"{100 * g['after_last_action_share_reaching_threshold']:.0f} % reach the rule. The demonstrations "
            "stop short of gym-pusht's success: a policy must go past what it was shown to succeed."
        )
    return lines + [""]


def filtered_bc_section(summaries: list[dict]) -> list[str]:
    """The filtered BC datasets (`benchmarks/filtered_bc.py`): which run's rollouts, how many kept."""
    if not summaries:
        return []
    lines = [
        "## Filtered BC data: the policy's own successful episodes",
        "",
        "The demonstrations never show the finish (see the data check below), so the recipe `fbc` trains the "
        "default recipe on the demonstrations followed by the successful episodes of a finished run's own "
        "rollouts (gym-pusht's 300-step limit; seeds disjoint from every evaluation), merged with LeRobot's "
        "`merge_datasets` (`python benchmarks/filtered_bc.py --run R --root D --summary S`; its main-job row "
        "is in the table above).",
        "",
        "| source run | rollouts (seeds) | rollout success % | kept episodes | median kept length | demos | "
        "merged episodes / frames | commit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for d in summaries:
        seeds = f"{d['rollout_episodes']} ({d['rollout_start_seed']}...)"
        median = statistics.median(d["kept_lengths"]) if d["kept_lengths"] else "-"
        lines.append(
            f"| `{d['run']}` | {seeds} | {d['rollout_pc_success']:.1f} | {d['kept_episodes']} | {median} | "
            f"{d['demo_episodes']} | {d['merged_episodes']} / {d['merged_frames']} | {d['git']['commit'][:7]} |"
        )
    return lines + [""]


def _load_recipes(path: Path) -> dict[str, list[dict]]:
    return {d.name: runs for d in sorted(path.glob("*")) if d.is_dir() and (runs := _load_dir(d))}


def default_recipe(by_recipe: dict[str, list[dict]], config_path: Path) -> str | None:
    """The recipe whose policy/training settings equal the committed state config's, if any; of several (the
    config's settings run as flags and as the config itself), the one with the most training seeds. A run
    on another dataset (`--dataset.*` flags) is never the default."""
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
        if same_policy and same_training and not other_data:
            matching.append((-len(runs), recipe))
    return min(matching)[1] if matching else None


def recipe_sections(results_dir: Path, md_path: Path, config_path: Path | None = None) -> list[str]:
    recipe_dir = results_dir / "recipe"
    by_recipe = _load_recipes(recipe_dir / "main_job")
    config_path = config_path or MODE_CONFIGS["state"]
    md_dir = md_path.parent
    lines = ["# PushT recipe (state mode, 2 CPU cores)", ""]
    lines += main_job_section(by_recipe, default_recipe(by_recipe, config_path))
    for recipe, sweeps in _load_recipes(recipe_dir / "sampler").items():
        lines += sampler_section(recipe, sweeps, recipe_dir / f"sampler_{recipe}.png", md_dir)
    for recipe, sweeps in _load_recipes(recipe_dir / "sampler_select").items():
        lines += selection_section(recipe, sweeps)
    for recipe, sweeps in _load_recipes(recipe_dir / "temperature").items():
        lines += temperature_section(recipe, sweeps)
    curves = [r for runs in by_recipe.values() for r in runs]
    lines += learning_curve_section(curves, recipe_dir / "learning_curve.png", md_dir)
    lines += heldout_section(_load_dir(recipe_dir / "heldout"))
    timing = [r for runs in _load_recipes(recipe_dir / "time_to_success").values() for r in runs]
    lines += time_to_success_section(timing)
    lines += filtered_bc_section(_load_dir(recipe_dir / "filtered_bc"))
    lines += data_check_section(results_dir / "pusht_data_check.json")
    return lines


if __name__ == "__main__":
    res = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("benchmarks/results")
    print("\n".join(recipe_sections(res, Path("BENCHMARKS.md"))))
