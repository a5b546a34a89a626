"""BENCHMARKS.md's Table II section: the bimanual insertion comparison (`insertion_comparison.py`), our numbers
beside the paper's, and the DAgger recipe's result apart from the table.

Reads `<results>/insertion/<noise>/<method>/*.json` (finished runs), `<results>/insertion/
reference_<noise>.json` (`insertion_reference.py`) and the DAgger recipe's final rollouts
`<results>/insertion/failures/<DAGGER_RECIPE>_seed<S>_final.json` (experiments/insertion_dagger_recipe.py).
Per run and metric, over its checkpoints: "mean of 5 best" and "best" (`report_stats.py`); across seeds
mean ± std. Metrics: success %, normalised return (docs/bimanual_insertion.md; "not measured" until the
reference file covers the evaluation seeds), the mean return in the env's [31] form, rollout time per episode.
A cell with no finished run says "not run". Runs with settings other than Table II's are trials
(docs/experiments/insertion_recipe_trials.md): one line counts them. Registered with `report_sections`;
plots `<results>/insertion/table2.png`.
"""

from __future__ import annotations

import json
import os
import statistics
from pathlib import Path

from comparison_protocol import HORIZON_KEYS, TABLE_DIFFUSION_STEPS, in_table, load_config, run_key
from report_sections import Context, HeadlineRow, headline, section, seed_range
from report_stats import (
    METHOD_LABELS,
    METHOD_ORDER,
    difference,
    fmt_difference,
    fmt_mean_std,
    fmt_seeds,
    fmt_set,
    fmt_spread,
    load_finished_runs,
    newest_per_seed,
    paper_numbers,
    ranking_lines,
    short_label,
    spread,
    top_k_mean,
    verdict,
)

from lerobot_tcfmp.benchmarking.insertion import NOISES, normalised_return, reference_mean
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT

HEADING = "Table II: bimanual insertion comparison"
METRICS = ("success", "normalised", "return")
CUT_METHODS = ("tcfmp_p2", "tcfmp_p3")  # cut for CPU time (the issue: "cut P2/P3 first")
# The sweep command that fills Table II.
SWEEP_COMMAND = (
    'TASK=insertion METHODS="tcfmp_p1 tcfmp_p4 fmp sfp diffusion" '
    f"DIFFUSION_INFERENCE_STEPS={TABLE_DIFFUSION_STEPS} bash benchmarks/sweep.sh"
)

# The differences the issue asks for (first minus second).
COMPARISONS = (("tcfmp_p4", "tcfmp_p1"), ("tcfmp_p1", "fmp"), ("tcfmp_p1", "diffusion"), ("sfp", "tcfmp_p1"))
# TC-FMP paper, Table II (insertion), as printed: noise -> method -> (avg return, max return, rollout time). Its
# returns are on [31]'s robot and reward scale, not ours.
PAPER = paper_numbers()
PAPER_TABLE_II = {n: {m: tuple(v) for m, v in rows.items()} for n, rows in PAPER["table_ii"]["rows"].items()}
PAPER_PROTOCOL = f"{PAPER['protocol']}; {PAPER['table_ii']['setting'].split('; ', 1)[1]}"
# The insertion DAgger recipe (experiments/insertion_dagger_recipe.py with its defaults: 2 DAgger rounds on the
# recipe `clip_h16_24_4_t0_ema999_8k_clock`): its final checkpoints' rollouts on the test seeds.
DAGGER_RECIPE = "dagger2_clip_h16_24_4_t0_ema999_8k_clock"
DAGGER_COMMAND = "python experiments/insertion_dagger_recipe.py --noise low --seed S"
PRIVILEGED = (
    "needs DAgger with the privileged scripted expert (it reads the simulator's true state) relabelling the "
    "policy's own states"
)
TRIALS_DOC = REPO_ROOT / "docs" / "experiments" / "insertion_recipe_trials.md"


def load_runs(results_dir: Path, include_quick: bool) -> dict[str, dict[str, list[dict]]]:
    """noise -> method -> finished runs."""
    grouped: dict[str, dict[str, list[dict]]] = {}
    for run in load_finished_runs(results_dir / "insertion", "*/*/*.json", include_quick):
        grouped.setdefault(run["noise"], {}).setdefault(run["method"], []).append(run)
    return grouped


def config_summary(cfg: dict) -> str:
    """One sentence on Table II's protocol (`comparison_protocol`), read from the insertion config `cfg`."""
    p = cfg["policy"]
    ema = f"an EMA of the weights ({p['ema_decay']:g})" if p.get("use_ema") else "no EMA of the weights"
    return (
        f"Every method at the budget of `configs/insertion_state_cpu.json`: {cfg['steps']} steps at "
        f"batch {cfg['batch_size']}, peak learning rate {p['optimizer_lr']:g} (cosine, {p['scheduler_warmup_steps']} "
        f"warm-up steps), H_o / H_p / H_a {p['n_obs_steps']} / {p['horizon']} / {p['n_action_steps']} "
        f"at 50 Hz, the same data and evaluation seeds; TC-FMP and FMP with the config's sampler "
        f"({p['solver'].capitalize()}-{p['num_inference_steps']}, temperature {p.get('noise_temperature', 1.0):g}, "
        f"w {p['guidance_scale']:g} for TC-FMP) and {ema}; SFP (its FiLM-MLP) and LeRobot's Diffusion Policy "
        f"(the same U-Net widths, GroupNorm, `observation.environment_state` min/max-normalised, sampled with "
        f"DDIM-{TABLE_DIFFUSION_STEPS} to fit the CPU) with their own training defaults otherwise "
        "(`benchmarks/comparison_protocol.py`). P2 and P3 are cut for CPU time."
    )


def split_by_protocol(
    grouped: dict[str, dict[str, list[dict]]], config: dict
) -> tuple[dict[str, dict[str, list[dict]]], dict[str, dict[str, list[dict]]]]:
    """(runs with Table II's settings (`comparison_protocol.in_table`), all other runs), each noise -> method ->
    runs. `--quick` smoke runs (only loaded with --include-quick; the table then says so) go to the table. The
    table counts a seed once: an older rerun of a seed (`newest_per_seed`) goes with the others, marked
    `_newer_in_table`."""
    at, other = {}, {}
    for noise, by_method in grouped.items():
        for method, runs in by_method.items():
            table = [run for run in runs if run.get("quick") or in_table(run, config)]
            newest, older = newest_per_seed(table)
            for run in older:
                run["_newer_in_table"] = True
            kept = {id(run) for run in newest}
            rest = [run for run in runs if id(run) not in kept]
            if newest:
                at.setdefault(noise, {})[method] = newest
            if rest:
                other.setdefault(noise, {})[method] = rest
    return at, other


def horizons_label(run: dict) -> str:
    return " / ".join(str(run["horizons"][k]) for k in HORIZON_KEYS)


def method_label(method: str, runs: list[dict]) -> str:
    """The method's name; for LeRobot's diffusion also its sampler (DDPM-100 unless the run used DDIM-N) and a raw
    environment_state; for SFP a first chunk other than the mean action."""
    label = METHOD_LABELS[method]
    if method == "diffusion" and runs:
        steps = {r.get("diffusion_inference_steps") for r in runs}
        samplers = sorted(f"DDIM-{n}" if n else "DDPM-100" for n in steps)
        label += ", " + "/".join(samplers)
        mappings = [(r.get("policy_config") or {}).get("normalization_mapping") for r in runs]
        if any(m is not None and m.get("ENV") != "MIN_MAX" for m in mappings):  # before commit 0da642b
            label += ", environment_state raw"
    if method == "sfp":
        starts = {run_key(r)["sampler"][1] for r in runs if "steps" in r and r.get("policy_config")}
        if starts - {"mean action"}:  # before commit 28a8998: the first chunk from 0
            label += ", first chunk from " + "/".join(sorted("0" if s == "zero" else s for s in starts))
    return label


def load_reference(results_dir: Path, noise: str) -> dict | None:
    path = results_dir / "insertion" / f"reference_{noise}.json"
    return json.loads(path.read_text()) if path.is_file() else None


def checkpoint_normalised(checkpoint: dict, episode_length: int, reference: dict | None) -> float | None:
    if reference is None or reference.get("episode_length") != episode_length:
        return None
    return normalised_return(checkpoint["sum_rewards"], checkpoint["seeds"], reference)


def summarize_run(run: dict, reference: dict | None) -> dict:
    """Per-run numbers over its checkpoints: mean of 5 best and best of each metric."""
    length = run["eval"]["max_episode_steps"]
    values = {
        "success": [float(c["pc_success"]) for c in run["checkpoints"]],
        "return": [float(c["avg_sum_reward"]) for c in run["checkpoints"]],
        "normalised": [checkpoint_normalised(c, length, reference) for c in run["checkpoints"]],
    }
    out = {
        "rollout_s": statistics.fmean(c["eval_ep_s"] for c in run["checkpoints"]),
        "n_checkpoints": len(run["checkpoints"]),
        "episodes": run["checkpoints"][0]["n_episodes"],
    }
    for metric, vals in values.items():
        if any(v is None for v in vals):
            out[f"{metric}_top5"] = out[f"{metric}_best"] = None
        else:
            out[f"{metric}_top5"], out[f"{metric}_best"] = top_k_mean(vals), max(vals)
    return out


def aggregate(runs: list[dict], reference: dict | None) -> dict:
    per_run = [summarize_run(r, reference) for r in runs]
    seeds = [r["seed"] for r in runs]
    cell = {
        "seeds": sorted(r["seed"] for r in runs),
        "steps": sorted({r["steps"] for r in runs}),
        "n_checkpoints": sorted({s["n_checkpoints"] for s in per_run}),
        "episodes": sorted({s["episodes"] for s in per_run}),
        "quick": any(r.get("quick") for r in runs),
        "rollout_s": spread([s["rollout_s"] for s in per_run], seeds),
    }
    for metric in METRICS:
        for kind in ("top5", "best"):
            vals = [s[f"{metric}_{kind}"] for s in per_run]
            cell[f"{metric}_{kind}"] = None if any(v is None for v in vals) else spread(vals, seeds)
    return cell


def _fmt(s: dict | None, digits: int = 1) -> str:
    return "not measured" if s is None else fmt_spread(s, digits)


def noise_table(noise: str, by_method: dict[str, list[dict]], reference: dict | None) -> list[str]:
    cells = {m: aggregate(runs, reference) for m, runs in by_method.items()}
    lines = [f"### Noise {noise}", ""]
    if any(c["quick"] for c in cells.values()):
        lines += ["**Includes `--quick` smoke-test results (a few training steps): not a benchmark.**", ""]
    lines += [
        "| Method | seeds | steps | checkpoints x rollouts | success %, mean of 5 best | success %, best | "
        "normalised return, mean of 5 best | normalised return, best | return [31], mean of 5 best | "
        "return [31], best | rollout s / episode |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method in METHOD_ORDER:
        label = METHOD_LABELS[method]
        if method not in cells:
            why = "cut for CPU time" if method in CUT_METHODS else "not run"
            lines.append(f"| {label} | {why} | | | | | | | | | |")
            continue
        c = cells[method]
        label = method_label(method, by_method[method])
        lines.append(
            f"| {label} | {len(c['seeds'])} ({', '.join(map(str, c['seeds']))}) | {fmt_set(c['steps'])} | "
            f"{fmt_set(c['n_checkpoints'])} x {fmt_set(c['episodes'])} | "
            + " | ".join(_fmt(c[f"{m}_{k}"]) for m in METRICS for k in ("top5", "best"))
            + f" | {_fmt(c['rollout_s'], 2)} |"
        )
    if reference is None:
        lines += [
            "",
            f"Normalised return not measured: run `python benchmarks/insertion_reference.py --noise {noise}`.",
        ]
    else:
        lines += ["", reference_line(reference, [r for runs in by_method.values() for r in runs])]
    lines += differences_table(cells)
    return lines


def prompt_claim(cells: dict[str, dict[str, dict]]) -> list[str]:
    """What Table II says about the paper's claim that a more specific prompt (P4) raises the return over the
    plain one (P1): P4 - P1 per noise level (mean of 5 best; success and normalised return), against the
    spread over the seeds both have (`report_stats.verdict`). The verdict is the normalised return's (the
    claim is about the return), the success rate's where the return is not measured."""
    parts, found = [], {"higher": [], "lower": [], "within": [], "untested": []}
    for noise in NOISES:
        p1, p4 = cells.get(noise, {}).get("tcfmp_p1"), cells.get(noise, {}).get("tcfmp_p4")
        if p1 is None or p4 is None:
            parts.append(f"noise {noise}: not run")
            found["untested"].append(noise)
            continue
        shared = difference(p4["success_top5"], p1["success_top5"])
        if shared["diff"] is None:
            parts.append(f"noise {noise}: no training seed in common")
            found["untested"].append(noise)
            continue
        metrics, kind = [], "untested"
        for metric, name in (("success", "success"), ("normalised", "normalised return")):
            if p1[f"{metric}_top5"] is None or p4[f"{metric}_top5"] is None:
                continue
            d = difference(p4[f"{metric}_top5"], p1[f"{metric}_top5"])
            v = verdict(d)
            kind = next((k for k in ("higher", "lower", "within") if v.startswith(k)), "untested")
            metrics.append(f"{name} {fmt_difference(d)} ({v})")
        parts.append(f"noise {noise}, seeds {fmt_seeds(shared)}: " + "; ".join(metrics))
        found[kind].append(noise)
    said = []
    if found["higher"]:
        said.append(f"support it at noise {' and '.join(found['higher'])}")
    if found["lower"]:
        said.append(f"contradict it at noise {' and '.join(found['lower'])}")
    if found["within"]:
        said.append(
            f"neither support nor refute it at noise {' and '.join(found['within'])} (within the spread over "
            "training seeds)"
        )
    if found["untested"]:
        said.append(
            f"cannot test it yet at noise {' and '.join(found['untested'])} (not run, or fewer than 2 shared "
            "seeds, or no spread)"
        )
    return [
        "**The prompts** (the paper: more specific prompts raise the return). TC-FMP P4 - P1, mean of 5 best: "
        + "; ".join(parts)
        + f". By the normalised return (the success rate where it is not measured), the data {'; '.join(said)}.",
        "",
    ]


def reference_line(reference: dict, runs: list[dict]) -> str:
    """The do-nothing and expert mean returns on the seeds the table's runs were evaluated on (the ones
    the normalised return uses), or on the reference's seeds if the runs' seeds differ or it lacks them."""
    seed_sets = {tuple(c["seeds"]) for r in runs for c in r["checkpoints"]}
    seeds = list(next(iter(seed_sets))) if len(seed_sets) == 1 else []
    if reference_mean(reference, "expert", "returns", seeds) is None:
        seeds = list(reference["seeds"])
        where = f"the reference's seeds {seeds[0]}-{seeds[-1]}"
    else:
        where = f"the evaluation seeds {seeds[0]}-{seeds[-1]} (the normalisation's)"

    def mean(policy: str, field: str) -> float:
        return reference_mean(reference, policy, field, seeds)

    return (
        f"References on {where}: do-nothing mean return {mean('do_nothing', 'returns'):.1f}, expert "
        f"{mean('expert', 'returns'):.1f} (success {100 * mean('expert', 'successes'):.0f} %)."
    )


def differences_table(cells: dict[str, dict]) -> list[str]:
    rows = []
    for a, b in COMPARISONS:
        if a not in cells or b not in cells:
            rows.append(f"| {METHOD_LABELS[a]} - {METHOD_LABELS[b]} | not run | | | |")
            continue
        parts, seeds = [], ""
        for metric in ("success", "normalised", "return"):
            x, y = cells[a][f"{metric}_top5"], cells[b][f"{metric}_top5"]
            if x is None or y is None:
                parts.append("not measured")
                continue
            d = difference(x, y)
            seeds = fmt_seeds(d)
            parts.append(fmt_difference(d) + ("" if d["diff"] is None else f" ({verdict(d)})"))
        rows.append(f"| {METHOD_LABELS[a]} - {METHOD_LABELS[b]} | {seeds} | " + " | ".join(parts) + " |")
    return [
        "",
        "Differences (first minus second, mean of 5 best, on the training seeds both methods have: means over "
        "those seeds ± standard error of the difference (Welch); 'higher' / 'lower' where |difference| / SE exceeds "
        "Student's t at Welch's degrees of freedom (95 %, two-sided; printed as '95 % needs t SE'), else 'within the "
        "spread'):",
        "",
        "| comparison | seeds | success % | normalised return | return [31] |",
        "|---|---|---|---|---|",
        *rows,
    ]


def compute_lines(table: dict[str, dict[str, list[dict]]], other: dict[str, dict[str, list[dict]]]) -> list[str]:
    """The CPU time the comparison's runs took (training + evaluation wall time, from their result files)."""

    def hours(groups: dict[str, dict[str, list[dict]]]) -> tuple[int, float, float]:
        runs = [r for by in groups.values() for rs in by.values() for r in rs if not r.get("quick")]
        train = sum(float(r.get("train_wall_s") or 0.0) for r in runs) / 3600
        return len(runs), train, sum(float(r.get("eval_wall_s") or 0.0) for r in runs) / 3600

    (n, train, evaluation), (n_other, train_o, eval_o) = hours(table), hours(other)
    if not n and not n_other:
        return []
    machines = sorted(
        {f"{r['machine'].get('cpu_cores_usable', r['machine'].get('cpu_cores'))} x {r['machine'].get('cpu_model')}"
         for g in (table, other) for by in g.values() for rs in by.values() for r in rs if r.get("machine")}
    )  # fmt: skip
    runs, others = f"{n} run{'s' * (n != 1)}", f"{n_other} run{'s' * (n_other != 1)}"
    return [
        f"Compute: the {runs} in Table II took {train + evaluation:.1f} h of wall time ({train:.1f} h training, "
        f"{evaluation:.1f} h evaluation); the {others} with other settings (trials, not in the table) "
        f"{train_o + eval_o:.1f} h; one "
        f"run at a time on {', '.join(machines) or 'not recorded'} (cores x CPU model; the result files record "
        "each run's machine).",
        "",
    ]


def other_settings_line(other: dict[str, dict[str, list[dict]]], out: Path) -> list[str]:
    """One line for the runs not in Table II (settings other than its, `comparison_protocol`, and older reruns of
    a seed): how many per noise and method, and where their tables are."""
    parts = []
    for noise in NOISES:
        for method in METHOD_ORDER:
            runs = [r for r in other.get(noise, {}).get(method, []) if not r.get("quick")]
            if runs:
                parts.append(f"{len(runs)} {METHOD_LABELS[method]} at noise {noise}")
    if not parts:
        return []
    doc = _link(TRIALS_DOC, out)
    return [
        "Not in Table II: the runs whose settings differ from its (earlier configs, probes, the baselines' earlier "
        "settings, `benchmarks/comparison_protocol.py`) or that are older reruns of a seed: "
        + ", ".join(parts)
        + f". They are trials, never averaged with the table; those of commit d794f7a are tabulated in [{doc}]({doc}).",
        "",
    ]


def _link(path: Path, out: Path) -> str:
    return Path(os.path.relpath(path, out.parent)).as_posix()


def demo_seeds(table: dict[str, dict[str, list[dict]]]) -> str:
    """The env seeds the table's demonstrations were recorded on (`data.generation.seeds` of its runs)."""
    spans = {tuple(((r.get("data") or {}).get("generation") or {}).get("seeds") or ()) for by in table.values()
             for rs in by.values() for r in rs}  # fmt: skip
    spans.discard(())
    return ", ".join(f"{a}-{b}" for a, b in sorted(spans)) or "not recorded"


def paper_beside(cells: dict[str, dict[str, dict]], config: dict, demos: str = "not recorded") -> list[str]:
    """Our Table II beside the paper's: its numbers as printed per noise level, how the settings differ, and
    the pairs of methods the two rank the other way round (ours: normalised return, mean of 5 best / best, with
    the difference over the shared seeds and its verdict)."""
    p = config["policy"]
    lines = [
        "### Beside the paper's Table II",
        "",
        f"The TC-FMP paper's Table II, as printed: avg / max return and rollout time; its protocol: {PAPER_PROTOCOL}. "
        "Ours differs, so this is not the paper's setting:",
        "",
        "- observation: the state only (the 36-D `agent_pos`), no images;",
        "- data: 200 scripted demonstrations per noise level (`tcfmp-generate-insertion`: the scripted expert, "
        f"env seeds {demos}), not human ones;",
        f"- horizons: H_o / H_p / H_a = {p['n_obs_steps']} / {p['horizon']} / {p['n_action_steps']} at 50 Hz, "
        "not 4 / 8 / 4;",
        f"- budget and evaluation: {config['steps']} training steps on 2 CPU cores; 3 training seeds x 5 "
        "checkpoints x 50 rollouts, so 'mean of 5 best' is the mean of every checkpoint; Diffusion Policy sampled "
        f"with DDIM-{TABLE_DIFFUSION_STEPS};",
        "- return's scale: the paper's return is on [31]'s UR5 setup and reward; ours is the env's return in its "
        "[31] form (tracking reward summed over the episode, +100 on success: negative for most policies here) "
        "and, for ranking, the normalised return (0 = doing nothing, 100 = the scripted expert): compare rankings, "
        "not values;",
        "- rollout time: the paper's as printed (its hardware); ours per episode on the CPU: not comparable.",
        "",
        "| Method | noise | ours: normalised return, mean of 5 best | ours: best | ours: success %, best | "
        "paper: avg return | paper: max return | paper: rollout time |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for noise in NOISES:
        for m in METHOD_ORDER:
            avg, best, t = PAPER_TABLE_II[noise][m]
            c = cells.get(noise, {}).get(m)
            ours = (
                f"{_fmt(c['normalised_top5'])} | {_fmt(c['normalised_best'])} | {_fmt(c['success_best'])}"
                if c
                else "not run | not run | not run"
            )
            lines.append(f"| {METHOD_LABELS[m]} | {noise} | {ours} | {avg:.1f} | {best:.1f} | {t} |")
    for noise in NOISES:
        ran = [m for m in METHOD_ORDER if cells.get(noise, {}).get(m, {}).get("normalised_top5")]
        if len(ran) < 2:
            continue
        for column, key, name in (
            (0, "normalised_top5", "avg (ours: mean of 5 best)"),
            (1, "normalised_best", "max (ours: best)"),
        ):
            paper = {m: PAPER_TABLE_II[noise][m][column] for m in ran}
            ours = {m: cells[noise][m][key] for m in ran}
            lines += ["", ranking_lines(paper, ours, f"Noise {noise}, order by {name}", "ours (normalised return)")]
    return [*lines, ""]


def plot_normalised(cells: dict[str, dict[str, dict]], path: Path) -> None:
    """Normalised return (mean of 5 best; mean ± std over seeds, dots = seeds) per method and noise."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(NOISES), figsize=(11, 4.5), squeeze=False)
    for ax, noise in zip(axes[0], NOISES):
        noise_cells = cells.get(noise, {})
        xs = range(len(METHOD_ORDER))
        for x, method in zip(xs, METHOD_ORDER):
            s = noise_cells.get(method, {}).get("normalised_top5")
            if s is None:
                ax.text(
                    x,
                    2,
                    "not run" if method not in noise_cells else "not measured",
                    ha="center",
                    va="bottom",
                    rotation=90,
                    fontsize=8,
                )
                continue
            ax.bar(x, s["mean"], yerr=s["std"] or 0.0, capsize=4, color="tab:blue" if "tcfmp" in method else "tab:gray")
            ax.scatter([x] * len(s["values"]), s["values"], color="black", s=12, zorder=3)
        ax.set_xticks(list(xs), ["DP", "FMP", "SFP", "P1", "P2", "P3", "P4"])
        ax.set_ylim(-5, 105)
        ax.set_ylabel("normalised return, mean of 5 best checkpoints")
        ax.set_title(f"insertion, noise {noise}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def dagger_runs(results_dir: Path) -> list[dict]:
    """The DAgger recipe's final rollouts, one file per training seed (newest name order), each with `_path`."""
    runs = []
    for path in sorted((results_dir / "insertion" / "failures").glob(f"{DAGGER_RECIPE}_seed*_final.json")):
        run = json.loads(path.read_text())
        if run.get("policy_overrides"):
            continue
        run["_path"] = str(path)
        run["_seed"] = int(path.stem.removeprefix(f"{DAGGER_RECIPE}_seed").removesuffix("_final"))
        runs.append(run)
    return sorted(runs, key=lambda r: r["_seed"])


def _seeds(run: dict) -> range:
    return range(run["start_seed"], run["start_seed"] + run["episodes"])


def dagger_lines(ctx: Context) -> list[str]:
    """The DAgger recipe's success on the test seeds, apart from Table II (it trains on more than the
    demonstrations)."""
    runs = dagger_runs(ctx.results)
    ctx.use(runs)
    if not runs:
        return []
    s = spread([r["pc_success"] for r in runs])
    per_seed = " / ".join(f"{r['pc_success']:.0f}" for r in runs)
    seeds = ", ".join(str(r["_seed"]) for r in runs)
    doc = ctx.link(TRIALS_DOC)
    return [
        "### The insertion DAgger recipe (not in Table II)",
        "",
        f"TC-FMP P1 at noise low with the recipe `{DAGGER_RECIPE}`: success {fmt_spread(s)} % over training "
        f"seeds {seeds} ({per_seed} %), each seed's final checkpoint rolled out on {runs[0]['episodes']} "
        f"episodes, env seeds {seed_range(x for r in runs for x in _seeds(r))}. It {PRIVILEGED}: two rounds of "
        "rolling the policy out (env seeds 300000... , disjoint from the test range) and training again on the "
        "demonstrations plus those states labelled with the expert's action; it also conditions on the episode "
        "clock. Neither is available to Table II's methods, and the recipe was chosen by trials evaluated on this "
        f"same test range ([{doc}]({doc})), so the number is not a held-out estimate. Command: "
        f"`{DAGGER_COMMAND}` (S = {seeds}).",
        "",
    ]


def insertion_sections(results_dir: Path, out: Path, include_quick: bool = False) -> list[str]:
    """Markdown lines of the Table II section (under its `## ` heading), and the plot."""
    grouped = load_runs(results_dir, include_quick)
    references = {noise: load_reference(results_dir, noise) for noise in NOISES}
    config = load_config()
    table, other = split_by_protocol(grouped, config)
    seeds = sorted({s for by in table.values() for rs in by.values() for r in rs for c in r["checkpoints"]
                    for s in c.get("seeds") or []})  # fmt: skip
    lines = [
        "State-based (the 36-D `agent_pos`), 200 scripted demonstrations per noise level, demonstrations only (no "
        "DAgger, no episode clock); every checkpoint evaluated through LeRobot's eval code "
        f"(`benchmarks/insertion_comparison.py`) on env seeds {seed_range(seeds) if seeds else 'none yet'}, which "
        f"the demonstrations never used. {config_summary(config)} The config's recipe (horizons, EMA, temperature) "
        "was chosen by trials evaluated on this same test range (docs/experiments/insertion_recipe_trials.md). "
        "Normalised return = 100 x (return - do-nothing) / (expert - do-nothing) on the same seeds "
        "(docs/bimanual_insertion.md). Cells: mean over training seeds ± sample std (min-max).",
        "",
    ]
    for noise in NOISES:
        lines += noise_table(noise, table.get(noise, {}), references[noise])
        lines.append("")
    cells = {n: {m: aggregate(r, references[n]) for m, r in by.items()} for n, by in table.items()}
    lines += prompt_claim(cells)
    lines += compute_lines(table, other)
    lines += other_settings_line(other, out)
    plot = results_dir / "insertion" / "table2.png"
    plot_normalised(cells, plot)
    lines += [
        f"![normalised return by method]({_link(plot, out)})",
        "",
        "Reproduce:",
        "",
        "```bash",
        f"{SWEEP_COMMAND}   # x noise low, high x seeds 0 1 2, resumable",
        "python benchmarks/insertion_reference.py --noise low && python benchmarks/insertion_reference.py --noise high",
        f"python benchmarks/report.py --results {results_dir.as_posix()}",
        "```",
        "",
    ]
    lines += paper_beside(cells, config, demo_seeds(table))
    return lines


@section(30, HEADING)
def table_two_section(ctx: Context) -> list[str]:
    grouped = load_runs(ctx.results, ctx.include_quick)
    ctx.use(r for by in grouped.values() for rs in by.values() for r in rs)
    ctx.use(p for p in (ctx.results / "insertion" / f"reference_{n}.json" for n in NOISES) if p.is_file())
    return insertion_sections(ctx.results, ctx.out, ctx.include_quick) + dagger_lines(ctx)


@headline(30)
def table_two_headline(ctx: Context) -> list[HeadlineRow]:
    grouped = load_runs(ctx.results, False)
    table, _ = split_by_protocol(grouped, load_config())
    rows = []
    for i, noise in enumerate(NOISES):
        reference = load_reference(ctx.results, noise)
        cells = {m: aggregate(r, reference) for m, r in table.get(noise, {}).items()}
        ours = [m for m in ("tcfmp_p1", "tcfmp_p4") if cells.get(m, {}).get("normalised_top5")]
        baselines = [m for m in ("diffusion", "fmp", "sfp") if cells.get(m, {}).get("normalised_top5")]
        if not ours or not baselines:
            continue
        best = max(baselines, key=lambda m: cells[m]["normalised_top5"]["mean"])

        def cell(m: str, cells: dict = cells) -> str:
            c = cells[m]
            return f"{short_label(m)} {fmt_mean_std(c['normalised_top5'])} ({fmt_mean_std(c['success_best'])} %)"

        seeds = sorted(
            {s for m in (*ours, best) for r in table[noise][m] for c in r["checkpoints"] for s in c["seeds"]}
        )
        n_seeds = sorted({len(cells[m]["seeds"]) for m in (*ours, best)})
        rows.append(
            HeadlineRow(
                30 + i / 10,
                f"Table II, bimanual insertion, noise {noise} (state, demonstrations only)",
                "normalised return, mean of 5 best (best-checkpoint success): TC-FMP "
                + ", ".join(cell(m) for m in ours)
                + f"; best baseline {cell(best)} ({fmt_set(n_seeds)} training seeds each)",
                f"5 checkpoints x 50 episodes per seed, env seeds {seed_range(seeds)}",
                SWEEP_COMMAND,
                HEADING,
            )
        )
    runs = dagger_runs(ctx.results)
    if runs:
        s = spread([r["pc_success"] for r in runs])
        rows.append(
            HeadlineRow(
                31,
                "Insertion DAgger recipe, noise low (TC-FMP P1)",
                f"{fmt_mean_std(s)} % success ({len(runs)} training seeds); it {PRIVILEGED}, and its recipe was "
                "chosen on the test seeds",
                f"final checkpoint x {runs[0]['episodes']} episodes per seed, env seeds "
                f"{seed_range(x for r in runs for x in _seeds(r))}",
                DAGGER_COMMAND,
                HEADING,
            )
        )
    return rows
