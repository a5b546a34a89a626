"""The Table II section of BENCHMARKS.md: the bimanual insertion comparison (`insertion_comparison.py`).

Reads `<results>/insertion/<noise>/<method>/*.json` (finished runs) and `<results>/insertion/
reference_<noise>.json` (`insertion_reference.py`). Per run and metric, over its checkpoints: "mean of 5
best" and "best" (`report_stats.py`); across seeds mean ± std. Metrics: success %, normalised return
(docs/bimanual_insertion.md; "not measured" until the reference file covers the evaluation seeds),
the mean return in the env's [31] form, rollout time per episode. A cell with no finished run says
"not run". Called by `report.py`; plots `<results>/insertion/table2.png`.
"""

from __future__ import annotations

import json
import os
import statistics
from pathlib import Path

from comparison_protocol import HORIZON_KEYS, TABLE_DIFFUSION_STEPS, in_table, load_config, run_key
from report_stats import (
    METHOD_LABELS,
    METHOD_ORDER,
    difference,
    fmt_difference,
    fmt_seeds,
    fmt_set,
    fmt_spread,
    load_finished_runs,
    newest_per_seed,
    rerun_ranks,
    spread,
    top_k_mean,
    verdict,
)

from lerobot_tcfmp.benchmarking.checkpoint_eval import EVAL_START_SEED
from lerobot_tcfmp.benchmarking.insertion import NOISES, normalised_return, reference_mean

METRICS = ("success", "normalised", "return")
CUT_METHODS = ("tcfmp_p2", "tcfmp_p3")  # cut for CPU time (the issue: "cut P2/P3 first")
# The sweep command that fills Table II.
SWEEP_COMMAND = (
    'TASK=insertion METHODS="tcfmp_p1 tcfmp_p4 fmp sfp diffusion" '
    f"DIFFUSION_INFERENCE_STEPS={TABLE_DIFFUSION_STEPS} bash benchmarks/sweep.sh"
)

# The differences the issue asks for (first minus second).
COMPARISONS = (("tcfmp_p4", "tcfmp_p1"), ("tcfmp_p1", "fmp"), ("tcfmp_p1", "diffusion"), ("sfp", "tcfmp_p1"))
# TC-FMP paper, Table II (insertion, "Avg / Max return", rollout time): no copy of its numbers is kept in
# this repository; fill in {method: (noise low avg, low max, noise high avg, high max, rollout time)} from
# the paper to print them beside ours. Its returns are on [31]'s robot and reward scale, not ours.
PAPER_TABLE_II: dict[str, tuple[str, str, str, str, str]] = {}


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
    """The method's name; "superseded rerun" when every run is an older rerun of its seed; for LeRobot's
    diffusion also its sampler (DDPM-100 unless the run used DDIM-N) and a raw environment_state; for SFP a
    first chunk other than the mean action."""
    label = METHOD_LABELS[method]
    if runs and all(r.get("_superseded") for r in runs):
        label += ", superseded rerun (the seed has a newer run)"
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
        f"{evaluation:.1f} h evaluation); the {others} listed apart below {train_o + eval_o:.1f} h; one "
        f"run at a time on {', '.join(machines) or 'not recorded'} (cores x CPU model; the result files record "
        "each run's machine).",
        "",
    ]


def other_budgets_table(other: dict[str, dict[str, list[dict]]], references: dict[str, dict | None]) -> list[str]:
    """Runs not in Table II: settings other than its (`comparison_protocol`: earlier configs, probes, another
    evaluation or demonstrations) and older reruns of a seed; one row per noise, method, settings and rerun
    rank."""
    rows = []
    for noise in NOISES:
        for method in METHOD_ORDER:
            same: dict[str, list[dict]] = {}
            for run in other.get(noise, {}).get(method, []):
                same.setdefault(json.dumps(run_key(run), sort_keys=True), []).append(run)
            by_key: dict[tuple[str, int], list[dict]] = {}
            for key, runs in same.items():  # a seed counts once per row: its older reruns get rows of their own
                for run, rank in zip(runs, rerun_ranks(runs)):
                    rank += bool(run.get("_newer_in_table"))  # the seed's newest run is in Table II
                    run["_superseded"] = rank > 0
                    by_key.setdefault((key, rank), []).append(run)
            for (key, _), runs in sorted(by_key.items(), key=lambda kv: (int(kv[1][0]["steps"]), kv[0])):
                c, lr = aggregate(runs, references.get(noise)), json.loads(key)["lr"]
                rows.append(
                    f"| {noise} | {method_label(method, runs)} | {runs[0]['steps']} | {horizons_label(runs[0])} | "
                    f"{'not recorded' if lr is None else f'{lr:g}'} | "
                    f"{len(c['seeds'])} ({', '.join(map(str, c['seeds']))}) | "
                    f"{fmt_set(c['n_checkpoints'])} x {fmt_set(c['episodes'])} | {_fmt(c['success_top5'])} | "
                    f"{_fmt(c['success_best'])} | {_fmt(c['normalised_top5'])} | {_fmt(c['rollout_s'], 2)} |"
                )
    if not rows:
        return []
    return [
        "### Runs with other settings (not in Table II)",
        "",
        "Comparison runs whose settings differ from Table II's (`benchmarks/comparison_protocol.py`: steps, "
        "horizons, learning rate, sampler, evaluation or demonstrations; earlier configs, probes, the baselines' "
        'earlier settings) and older reruns of a seed ("superseded rerun"); same metrics, never averaged with '
        "the table above.",
        "",
        "| noise | method | steps | H_o / H_p / H_a | peak lr | seeds | checkpoints x rollouts | "
        "success %, mean of 5 best | success %, best | normalised return, mean of 5 best | rollout s / episode |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def paper_table() -> list[str]:
    lines = [
        "Paper reference, TC-FMP paper Table II (Avg / Max return on [31]'s UR5 setup; not on our "
        "scale, so only the ranking is comparable):",
        "",
    ]
    if not PAPER_TABLE_II:
        return [
            *lines,
            "Not recorded in this repository: `PAPER_TABLE_II` in `benchmarks/report_insertion.py` "
            "is empty until the paper's numbers are copied in.",
            "",
        ]
    lines += [
        "| Method (paper) | low avg | low max | high avg | high max | rollout time |",
        "|---|---|---|---|---|---|",
    ]
    lines += [f"| {m} | " + " | ".join(v) + " |" for m, v in PAPER_TABLE_II.items()]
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


def data_label(run: dict) -> str:
    """What a run trained on: the demonstrations' format (1: raw expert actions, 2: within the per-step
    limits; `insertion_demos.DEMO_FORMAT`), their number when it is not the 200 of Table II, and `+ DAgger` when
    it trained on a merged `--train-data` set."""
    data = run.get("data") or {}
    label = f"demos v{(data.get('generation') or {}).get('format', 1)}"
    if data.get("episodes", 200) != 200:
        label += f", {data['episodes']} episodes"
    return label + (" + DAgger" if data.get("train_data") else "")


def episodes_cell(run: dict) -> str:
    """Rollouts per checkpoint, and their first seed when it is not the test seeds' (validation seeds)."""
    start = run["eval"].get("start_seed", EVAL_START_SEED)
    n = run["eval"]["episodes_per_checkpoint"]
    return str(n) if start == EVAL_START_SEED else f"{n}, validation seeds {start}..."


def recipe_table(results_dir: Path, comparison_runs: list[dict], other_runs: list[dict] = ()) -> list[str]:
    """TC-FMP P1 recipe trials at noise low: the comparison's own runs at Table II's budget (row "config"),
    its runs at other budgets (row "comparison, <steps> steps"), and those under
    `<results>/recipe_insertion/<name>/` (`insertion_comparison.py --horizons ... --noise-temperature ...
    --out <that folder>`), one row per run, success at every checkpoint."""
    rows = [("config", r) for r in comparison_runs]
    rows += [(f"comparison, {r['steps']} steps, H {horizons_label(r).replace(' ', '')}", r) for r in other_runs]
    for folder in sorted((results_dir / "recipe_insertion").glob("*")):
        rows += [(folder.name, r) for r in load_finished_runs(folder / "insertion", "low/tcfmp_p1/*.json")]
    if not rows:
        return []
    lines = [
        "### Recipe trials (TC-FMP P1, noise low)",
        "",
        "One training run per row, each checkpoint rolled out on the same evaluation seeds; H_o / H_p / H_a at "
        "50 Hz control, temperature = scale of the sampler's starting noise (0: every chunk from the mean), "
        "w = guidance scale at evaluation (1: no guidance, one network pass per step), EMA = decay of the "
        "average of the weights that every checkpoint is evaluated with (off: the raw weights), clock = the "
        "episode clock's rate (`episode_clock_fps`: conditioned on the time since the reset; off: not); data = "
        "demonstrations v1 (the expert's raw actions) or v2 (within the robot's per-step limits, "
        "docs/bimanual_insertion.md).",
        "",
        "| recipe | data | seed | widths | batch | lr | EMA | clock | H_o / H_p / H_a | temperature | w | steps | "
        "episodes | success % per checkpoint | best | train min | commit |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows:
        h = r["horizons"]
        temp = r.get("noise_temperature")
        cfg = r.get("policy_config") or {}
        temp = cfg.get("noise_temperature", 1.0) if temp is None else temp
        widths = "/".join(str(d) for d in r.get("down_dims") or cfg.get("down_dims") or []) or "?"
        lr, w = (("?" if v is None else f"{v:g}") for v in (cfg.get("optimizer_lr"), cfg.get("guidance_scale")))
        ema = f"{cfg['ema_decay']:g}" if cfg.get("use_ema") else "off"
        clock = f"{cfg['episode_clock_fps']:g} Hz" if cfg.get("episode_clock_fps") else "off"
        curve = " / ".join(f"{c['pc_success']:.0f}" for c in r["checkpoints"])
        steps = ", ".join(str(c["step"] // 1000) + "k" for c in r["checkpoints"])
        commit = ((r.get("git") or {}).get("commit") or "?")[:7]
        lines.append(
            f"| {name} | {data_label(r)} | {r['seed']} | {widths} | {r.get('batch_size', '?')} | {lr} | {ema} | "
            f"{clock} | "
            f"{h['n_obs_steps']} / {h['horizon']} / {h['n_action_steps']} | {temp:g} | {w} | "
            f"{steps} | {episodes_cell(r)} | {curve} | "
            f"{max(c['pc_success'] for c in r['checkpoints']):.0f} | {r['train_wall_s'] / 60:.1f} | {commit} |"
        )
    return [*lines, "", *recipe_seed_summary(results_dir, rows)]


def final_rollouts(results_dir: Path, name: str, run: dict) -> tuple[int, float] | None:
    """The step and the success % of the final checkpoint of recipe `name`'s `run` in its own rollouts: the
    recipe's `<name>_seed<S>_final` file (its checkpoint, chosen by the recipe's rule), else the last checkpoint
    rolled out by `insertion_failures.py --name <name>_seed<S>_<step>k` (no overrides); None if neither exists."""
    from lerobot_tcfmp.benchmarking.insertion_failures import summarize

    folder = results_dir / "insertion" / "failures"
    last = run["checkpoints"][-1]["step"]
    for path in (
        folder / f"{name}_seed{run['seed']}_final.json",
        folder / f"{name}_seed{run['seed']}_{last // 1000}k.json",
    ):
        if not path.is_file():
            continue
        f = json.loads(path.read_text())
        if f.get("policy_overrides"):
            continue
        ckpt = f.get("checkpoint")
        step = next((c["step"] for c in run["checkpoints"] if ckpt is not None and c.get("path") == ckpt), last)
        ends = summarize(f["per_episode"])
        return step, 100.0 * ends["counts"]["success"] / ends["episodes"]
    return None


def recipe_seed_summary(results_dir: Path, rows: list[tuple[str, dict]]) -> list[str]:
    """The recipes run on more than one training seed: per checkpoint step, the success over seeds
    (mean ± std (min-max)); the final checkpoint's success in its own rollouts (`final_rollouts`) once every
    seed has them."""
    by_recipe: dict[str, dict[int, dict]] = {}
    for name, r in rows:
        by_recipe.setdefault(name, {})[r["seed"]] = r  # one run per seed (the newest, as load_finished_runs sorts)
    multi = {n: runs for n, runs in by_recipe.items() if len(runs) > 1}
    if not multi:
        return []
    lines = [
        "Recipes run on more than one training seed: success % per checkpoint over the seeds (mean ± std "
        "(min-max), the episodes of the table above); 'final checkpoint, own rollouts': every seed's final "
        "checkpoint rolled out again by `insertion_failures.py` (its rows in the table below: 100 episodes, seeds "
        "100000..., unless that table says otherwise). The final checkpoint is the last one, or the step the "
        "recipe's rule chose (`--rollout-step best`: the best on validation seeds, never on these); its steps "
        "per seed are in the last column.",
        "",
        "| recipe | seeds | "
        + "success % at checkpoint k (k = 1, 2, ...) | best checkpoint | final checkpoint, own rollouts | "
        "final steps |",
        "|---|---|---|---|---|---|",
    ]
    for name, runs in sorted(multi.items()):
        seeds = sorted(runs)
        n_ckpt = min(len(runs[s]["checkpoints"]) for s in seeds)
        per_step = []
        for i in range(n_ckpt):
            step = runs[seeds[0]]["checkpoints"][i]["step"]
            vals = [runs[s]["checkpoints"][i]["pc_success"] for s in seeds]
            per_step.append(f"{step // 1000}k: {fmt_spread(spread(vals), 0)}")
        best = spread([max(c["pc_success"] for c in runs[s]["checkpoints"]) for s in seeds])
        finals = [f for f in (final_rollouts(results_dir, name, runs[s]) for s in seeds) if f is not None]
        if len(finals) == len(seeds):
            final_cell = fmt_spread(spread([pc for _, pc in finals]), 1)
            steps_cell = " / ".join(f"{step // 1000}k" for step, _ in finals)
        else:
            final_cell, steps_cell = "not measured", ""
        lines.append(
            f"| {name} | {fmt_set(seeds)} | {'; '.join(per_step)} | {fmt_spread(best, 0)} | {final_cell} | "
            f"{steps_cell} |"
        )
    return [*lines, ""]


def dagger_table(results_dir: Path) -> list[str]:
    """The DAgger rounds' data (`benchmarks/insertion_dagger.py` summaries): which policy was rolled out, how
    it did on those rollouts, and how many expert-labelled frames joined the demonstrations."""
    files = sorted((results_dir / "insertion" / "dagger").glob("*.json"))
    if not files:
        return []
    lines = [
        "DAgger data (`benchmarks/insertion_dagger.py`): the policy rolled out (rollouts: episodes (first seed...), "
        "seeds disjoint from the recording and evaluation seeds), every visited "
        "state labelled with the scripted expert's action, merged after the demonstrations; the recipe rows "
        "named `dagger*` train on it (`insertion_comparison.py --train-data`).",
        "",
        "| round | policy rolled out | noise | rollouts | success % | labelled frames | merged episodes, frames |",
        "|---|---|---|---|---|---|---|",
    ]
    row_of_run = {}  # training run folder -> the recipe row that evaluated its checkpoints
    for folder in sorted((results_dir / "recipe_insertion").glob("*")):
        for run in load_finished_runs(folder / "insertion", "low/tcfmp_p1/*.json"):
            for c in run["checkpoints"]:
                row_of_run[Path(c["path"]).parts[-4]] = folder.name
    for path in files:
        r = json.loads(path.read_text())
        parts = Path(r["checkpoint"]).parts  # .../<method>/<run>/checkpoints/<step>/pretrained_model
        policy = f"{'/'.join(parts[-5:-3])}, step {parts[-2]}" if len(parts) >= 5 else r["checkpoint"]
        if len(parts) >= 5 and parts[-4] in row_of_run:
            policy = f"recipe row {row_of_run[parts[-4]]}, step {int(parts[-2]) // 1000}k"
        lines.append(
            f"| {path.stem} | {policy} | {r['noise']} | {r['rollout_episodes']} ({r['rollout_start_seed']}...) | "
            f"{r['rollout_pc_success']:.0f} | "
            f"{r['labelled_frames']} | {r['merged_episodes']}, {r['merged_frames']} |"
        )
    return [*lines, ""]


def predictability_table(results_dir: Path) -> list[str]:
    """The diagnostic of `benchmarks/insertion_predictability.py`: held-out error of a ridge regression from the
    last H_o observations to the expert's action, per noise level that has a result file."""
    lines = []
    for noise in NOISES:
        path = results_dir / "insertion" / f"predictability_{noise}.json"
        if not path.is_file():
            continue
        r = json.loads(path.read_text())
        if not lines:
            lines += [
                "### How predictable the expert's action is (diagnostic)",
                "",
                "Ridge regression from the last H_o observations to the expert's action, fitted on expert "
                "rollouts and scored on held-out episodes: mean |error| of the position deltas dp in mm (x / y / z), "
                "the mean |dp| beside it. noisy = the observation the policy gets; noise-free = the same state "
                "without observation noise; + step = also the step index (the expert follows a clock-driven "
                "reference the observation does not contain). "
                "Command: `python benchmarks/insertion_predictability.py --noise <level>`.",
                "",
            ]
        lines += [
            f"Noise {noise}: {r['episodes']} expert episodes ({r['frames']} frames), the last {r['test_episodes']} "
            f"held out, commit {(r.get('git') or {}).get('commit', '?')[:7]}.",
            "",
            "| phase | observation | H_o | dp error x / y / z (mm) | mean abs dp (mm) | 6D error |",
            "|---|---|---|---|---|---|",
        ]
        for row in sorted(r["rows"], key=lambda x: (x["phase"] != "carry", x["source"], x["n_obs_steps"])):
            x, y, z = row["dp_abs_err_mm_xyz"]
            lines.append(
                f"| {row['phase']} | {row['source']} | {row['n_obs_steps']} | {x:.2f} / {y:.2f} / {z:.2f} | "
                f"{row['dp_abs_mm']:.2f} | {row['rot6d_abs_err']:.4f} |"
            )
        lines.append("")
    return lines


def noise_split_table(results_dir: Path) -> list[str]:
    """`benchmarks/insertion_noise_split.py`'s results: one checkpoint per row, success % (mean return) with no
    noise, the action half, the observation half and the full level, on the same seeds."""
    files = sorted((results_dir / "insertion" / "noise_split").glob("*.json"))
    if not files:
        return []
    lines = [
        "### Which noise costs the policy (diagnostic)",
        "",
        "One checkpoint per row, rolled out on the same seeds in envs that differ only in the noise: none, the "
        "level's action noise alone, its observation noise alone (F/T included), both. Cells: success % "
        "(mean return). Command: `python benchmarks/insertion_noise_split.py --checkpoint <dir> --name <row>`.",
        "",
        "| checkpoint | level | episodes | evaluation overrides | none | action only | observation only | both |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for path in files:
        r = json.loads(path.read_text())
        over = ", ".join(f"{k}={v}" for k, v in r["policy_overrides"].items()) or "none"
        cells = []
        for condition in ("none", "action", "observation", "both"):
            c = r["conditions"].get(condition)
            cells.append("not run" if c is None else f"{c['pc_success']:.0f} ({c['avg_sum_reward']:.1f})")
        lines.append(f"| {path.stem} | {r['level']} | {r['episodes']} | {over} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def open_loop_table(results_dir: Path) -> list[str]:
    """`benchmarks/insertion_open_loop.py`'s result: the expert's success when it re-plans only every k steps."""
    path = results_dir / "insertion" / "open_loop.json"
    if not path.is_file():
        return []
    r = json.loads(path.read_text())
    noises = list(dict.fromkeys(row["noise"] for row in r["rows"]))
    ks = sorted({row["k"] for row in r["rows"]})
    cell = {(row["noise"], row["k"]): row for row in r["rows"]}
    lines = [
        "### How long a plan can run open-loop (diagnostic, no learned model)",
        "",
        "The scripted expert plans k actions from the true state on a noise-free copy of the env, then they are "
        "executed in the noisy env without feedback (k = 1: the expert as it records the demonstrations). Cells: "
        f"successes / episodes, seeds {r['start_seed']}..., {r['max_steps']}-step limit. Command: "
        f"`{' '.join(r['command'])}` (commit {r['git']['commit'][:7]}).",
        "",
        "| noise | " + " | ".join(f"k = {k}" for k in ks) + " |",
        "|---|" + "---|" * len(ks),
    ]
    for noise in noises:
        cells = []
        for k in ks:
            row = cell.get((noise, k))
            cells.append("not run" if row is None else f"{row['successes']} / {row['episodes']}")
        lines.append(f"| {noise} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def heldout_loss_table(results_dir: Path) -> list[str]:
    """`benchmarks/insertion_heldout_loss.py`'s results: each checkpoint's loss on its training demonstrations
    and on fresh ones, beside its success."""
    files = sorted((results_dir / "insertion" / "heldout_loss").glob("*.json"))
    if not files:
        return []
    lines = [
        "### Training vs held-out loss (diagnostic)",
        "",
        "Each checkpoint's flow-matching loss (fixed noise and flow times, the same for both sets) on evenly "
        "spaced windows of its training demonstrations and of fresh expert demonstrations recorded with the same "
        "settings on other seeds. Command: `python benchmarks/insertion_heldout_loss.py --run <result file>`.",
        "",
        "| recipe | seed | noise | held-out episodes (seeds) | step | train loss | held-out loss | held-out / train | "
        "success % (50 episodes) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for path in files:
        r = json.loads(path.read_text())
        for p in r["points"]:
            lines.append(
                f"| {r['recipe']} | {r['seed']} | {r['noise']} | "
                f"{r['heldout_episodes']} ({r['heldout_start_seed']}...) "
                f"| {p['step'] // 1000}k | {p['train_loss']:.4f} | {p['heldout_loss']:.4f} | "
                f"{p['heldout_loss'] / p['train_loss']:.2f} | {p['pc_success']:.0f} |"
            )
    return [*lines, ""]


def _mean_cell(point: dict) -> str:
    return f"{point['mse_predict_mean']:.4f}" if "mse_predict_mean" in point else "not measured"


def _ratio_cell(point: dict) -> str:
    return f"{point['mse'] / point['mse_predict_mean']:.2f}" if "mse_predict_mean" in point else "not measured"


def chunk_error_table(results_dir: Path) -> list[str]:
    """`benchmarks/insertion_chunk_error.py`'s results: each checkpoint's sampled chunk against the demonstrated
    one on its own training windows, beside predicting 0."""
    files = sorted((results_dir / "insertion" / "chunk_error").glob("*.json"))
    if not files:
        return []
    lines = [
        "### Offline chunk error on the training windows (diagnostic)",
        "",
        "Each checkpoint's sampled first H_a actions (its own sampler) against the demonstrated ones on evenly "
        "spaced windows of its training demonstrations: mean squared error in normalised action units (MIN_MAX, "
        "[-1, 1] per dimension), beside always predicting 0 (the middle of each range) or the dataset's mean "
        "action (the best constant). At or above the latter, the policy reproduces nothing of its own "
        "demonstrations. SFP starts each chunk on the demonstrated current action (it streams on from its "
        "previous chunk's end) and is scored on the actions it predicts (2..H_a). Command: `python "
        "benchmarks/insertion_chunk_error.py --run <result file>`.",
        "",
        "| method | noise | seed | peak lr | environment_state | sampler override | step | windows | chunk MSE | "
        "predicting 0 | predicting the mean action | chunk MSE / mean's | success % (50 episodes) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for path in files:
        r = json.loads(path.read_text())
        lr = "not recorded" if r.get("lr") is None else f"{r['lr']:g}"
        env = r.get("environment_state") or ("raw" if r["method"] == "diffusion" else "min/max")
        override = ", ".join(f"{k}={v}" for k, v in (r.get("policy_overrides") or {}).items()) or "none"
        for p in r["points"]:
            lines.append(
                f"| {METHOD_LABELS[r['method']]} | {r['noise']} | {r['seed']} | {lr} | {env} | {override} | "
                f"{p['step'] / 1000:g}k | "
                f"{p['windows']} | {p['mse']:.4f} | {p['mse_predict_zero']:.4f} | {_mean_cell(p)} | "
                f"{_ratio_cell(p)} | {p['pc_success']:.0f} |"
            )
    return [*lines, ""]


def failures_table(results_dir: Path) -> list[str]:
    """`benchmarks/insertion_failures.py`'s results: one checkpoint per row, how many episodes end in each class
    of `lerobot_tcfmp.benchmarking.insertion_failures.CLASSES`."""
    from lerobot_tcfmp.benchmarking.insertion_failures import CLASSES, LOST_GRASP_MM, summarize

    files = sorted((results_dir / "insertion" / "failures").glob("*.json"))
    if not files:
        return []
    lines = [
        "### Where the episodes end (diagnostic)",
        "",
        "One checkpoint per row; every episode's last state classified from the simulator's true state "
        "(`lerobot_tcfmp.benchmarking.insertion_failures`: away = a far peg > 1 cm off its hole in xy; above = "
        "near in xy, the holes above the peg tips; on the pegs = below the tips, not seated); the grippers' median "
        "slide on the adapter by the end (mm; row `expert_low`: the scripted expert's own episodes). "
        "Cells: episodes. Command: `python benchmarks/insertion_failures.py "
        "--checkpoint <dir> --name <row>` (rows with averaged weights: `benchmarks/checkpoint_average.py "
        "--checkpoints <dirs of one run> --out <dir>` first).",
        "",
        "| checkpoint | noise | evaluation overrides | episodes | "
        + " | ".join(CLASSES)
        + " | failures ever within 3 mm in xy | failures never within 30 mm in xy (carry unfinished) | "
        "failures' median end xy error (mm) | median slide (mm), successes / failures | "
        f"failures that lost the grasp (slide > {LOST_GRASP_MM:.0f} mm; of them lost in the carry) | s / episode |",
        "|---|---|---|---|" + "---|" * len(CLASSES) + "---|---|---|---|---|---|",
    ]
    for path in files:
        r = json.loads(path.read_text())
        s = summarize(r["per_episode"])  # the current classification, whatever the file's summary says
        over = ", ".join(f"{k}={v}" for k, v in r["policy_overrides"].items()) or "none"
        if r.get("averaged_from"):  # benchmarks/checkpoint_average.py: the folder's inputs, one run
            steps = "/".join(str(int(Path(c).parent.name)) for c in r["averaged_from"])
            over = f"weights averaged over steps {steps}" + ("" if over == "none" else f"; {over}")
        med = "-" if s["failed_median_end_xy_mm"] is None else f"{s['failed_median_end_xy_mm']:.1f}"
        n_failed = s["episodes"] - s["counts"]["success"]
        slide = " / ".join("-" if v is None else f"{v:.0f}" for v in s["median_slip_mm"].values())
        in_carry = s["lost_grasp_in_carry"]  # None: a file from before the slide trace, counted by the end slide
        carry = " (end slide; no trace)" if in_carry is None else f" ({in_carry} in the carry)"
        lines.append(
            f"| {path.stem} | {r['noise']} | {over} | {s['episodes']} | "
            + " | ".join(str(s["counts"][c]) for c in CLASSES)
            + f" | {s['failed_ever_captured']} of {n_failed} | {s['failed_never_near']} of {n_failed} | {med} | "
            f"{slide} | {s['failed_lost_grasp']} of {n_failed}{carry} | {r['eval_ep_s']:.2f} |"
        )
    return [*lines, ""]


def insertion_sections(results_dir: Path, out: Path, include_quick: bool = False) -> list[str]:
    """Markdown lines of the Table II section, and the plot."""
    grouped = load_runs(results_dir, include_quick)
    references = {noise: load_reference(results_dir, noise) for noise in NOISES}
    config = load_config()
    table, other = split_by_protocol(grouped, config)
    lines = [
        "# Bimanual insertion comparison (TC-FMP paper, Table II)",
        "",
        "State-based (the 36-D `agent_pos`), 200 expert demonstrations per noise level (no DAgger, no episode "
        "clock: the paper's setting), every checkpoint "
        "evaluated through LeRobot's eval code on seeds 100000, ... that the demonstrations never used "
        f"(`benchmarks/insertion_comparison.py`). {config_summary(config)} "
        "Normalised return = 100 x (return - do-nothing) / "
        "(expert - do-nothing) on the same seeds (docs/bimanual_insertion.md). Cells: mean over training "
        "seeds ± sample std (min-max).",
        "",
    ]
    for noise in NOISES:
        lines += noise_table(noise, table.get(noise, {}), references[noise])
        lines.append("")
    cells = {n: {m: aggregate(r, references[n]) for m, r in by.items()} for n, by in table.items()}
    lines += prompt_claim(cells)
    lines += compute_lines(table, other)
    lines += other_budgets_table(other, references)
    lines += recipe_table(
        results_dir, table.get("low", {}).get("tcfmp_p1", []), other.get("low", {}).get("tcfmp_p1", [])
    )
    lines += dagger_table(results_dir)
    lines += noise_split_table(results_dir)
    lines += failures_table(results_dir)
    lines += heldout_loss_table(results_dir)
    lines += chunk_error_table(results_dir)
    lines += open_loop_table(results_dir)
    lines += predictability_table(results_dir)
    lines += paper_table()
    plot = results_dir / "insertion" / "table2.png"
    plot_normalised(cells, plot)
    lines += [
        f"![normalised return by method]({os.path.relpath(plot, out.parent)})",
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
    return lines
