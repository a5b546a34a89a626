"""BENCHMARKS.md's section on few-pass sampling (issue 44): inference time grids and distilled students on the
state PushT main job's checkpoints. Reads `<results>/few_pass/`:

- `time_grids_validation/seed<S>.json`, `test/seed<S>.json`: `experiments/sampler_sweep.py` on each training
  seed's checkpoint (validation seeds 200000-, test seeds 100000-);
- `students_validation/<label>_seed<S>.json`, `students_test/<label>_seed<S>.json`: the same script on each
  distilled student (`tcfmp-distill`);
- `validation_e300/*.json`, `students_validation_e300/<label>_seed<S>.json`: the same on 300 validation episodes
  (200000-200299), to choose among student recipes on one training seed with less noise;
- `latency/*.json`: `benchmarks/latency.py --checkpoints` (a teacher, its samplers and its student).

Registered with `report_sections`."""

from __future__ import annotations

import itertools
import statistics
from collections import defaultdict
from pathlib import Path

from report_sections import Context, HeadlineRow, headline, section, seed_range
from report_stats import fmt_mean_std, read_json_files, spread

HEADING = "Few-pass sampling"


def sampler_rows(runs: list[dict], students: bool = False) -> dict[tuple, dict[int, dict]]:
    """(what, grid, steps, w) -> {training seed: entry} over sweep files (students: `what` is the file's label)."""
    rows: dict[tuple, dict[int, dict]] = defaultdict(dict)
    for run in runs:
        what = run.get("label") if students else "teacher"
        for entry in run["entries"].values():
            key = (what, entry.get("time_grid") or "uniform", entry["steps"], entry["guidance_scale"])
            rows[key][run["train_seed"]] = entry
    return rows


def _passes(entry: dict) -> str:
    factor = entry.get("cfg_batch_factor", 1)
    return f"{entry['velocity_evaluations']}" + (f" (batch {factor}B)" if factor != 1 else " (batch B)")


def table(rows: dict[tuple, dict[int, dict]], first_seed: int, episodes: int) -> list[str]:
    """A markdown table: one row per sampler, success and avg max reward as mean ± std over training seeds."""
    lines = [
        "| policy | sampler | time grid | network passes per chunk | success % (seeds) | avg max reward | "
        "training seeds |",
        "|---|---|---|---|---|---|---|",
    ]

    def order(key):
        what, grid, steps, _w = key
        return (what != "teacher", what, grid != "uniform", grid, steps)

    for key in sorted(rows, key=order):
        what, grid, steps, w = key
        per_seed = rows[key]
        seeds = sorted(per_seed)
        success = [per_seed[s]["pc_success"] for s in seeds]
        reward = [per_seed[s]["avg_max_reward"] for s in seeds]
        entry = per_seed[seeds[0]]
        name = "teacher (the main job's checkpoint)" if what == "teacher" else f"student `{what}`"
        lines.append(
            f"| {name} | Euler-{steps}, w = {w:g} | {grid} | {_passes(entry)} | {fmt_mean_std(spread(success))} "
            f"({', '.join(f'{x:.0f}' for x in success)}) | {statistics.mean(reward):.3f} | {len(seeds)} |"
        )
    lines += ["", f"{episodes} episodes per cell, env seeds {seed_range(range(first_seed, first_seed + episodes))}."]
    return lines


def _range_tables(ctx: Context, teachers: Path, students: Path, what: str) -> list[str]:
    runs = read_json_files(teachers) if teachers.is_dir() else []
    student_runs = read_json_files(students) if students.is_dir() else []
    if not runs and not student_runs:
        return []
    ctx.use(runs + student_runs)
    rows = sampler_rows(runs)
    rows.update(sampler_rows(student_runs, students=True))
    first = (runs or student_runs)[0]
    lines = [f"**{what}**", "", *table(rows, first["start_seed"], first["episodes"]), ""]
    plot = plot_success_vs_passes(rows, teachers.parent / f"success_vs_passes_{teachers.name}.png")
    if plot is not None:
        ctx.use([plot])
        lines += [f"![success against network passes, {teachers.name}]({ctx.link(plot)})", ""]
    return lines


def plot_success_vs_passes(rows: dict[tuple, dict[int, dict]], path: Path) -> Path | None:
    """Success against network passes per chunk on one evaluation range: the teacher's Euler on the uniform grid
    as a line, its other time grids and each student as points (mean ± std over training seeds). None without
    the teacher's uniform grid."""

    def points(what, grid):
        out = []
        for key in sorted(k for k in rows if k[:2] == (what, grid)):
            per_seed = rows[key]
            seeds = sorted(per_seed)
            first = per_seed[seeds[0]]
            x = spread([per_seed[s]["pc_success"] for s in seeds])
            out.append((first["velocity_evaluations"], x["mean"], x["std"] or 0.0, len(seeds), key[3]))
        return sorted(out)

    euler = points("teacher", "uniform")
    if not euler:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 4))
    ax.errorbar([p[0] for p in euler], [p[1] for p in euler], yerr=[p[2] for p in euler], marker="o", capsize=3,
                label=f"teacher, Euler, uniform grid, w = {'/'.join(sorted({f'{p[4]:g}' for p in euler}))} "
                      f"({max(p[3] for p in euler)} seeds)")  # fmt: skip
    series = sorted({(k[0], k[1]) for k in rows} - {("teacher", "uniform")})
    for marker, (what, grid) in zip(itertools.cycle("s^Dv<>ph"), series):
        pts = points(what, grid)
        name = f"teacher, Euler, {grid} grid" if what == "teacher" else f"student {what}"
        ax.errorbar([p[0] for p in pts], [p[1] for p in pts], yerr=[p[2] for p in pts], marker=marker, capsize=3,
                    linestyle="none", label=f"{name} ({max(p[3] for p in pts)} seeds)")  # fmt: skip
    ax.set_xscale("log", base=2)
    ax.set_xticks([1, 2, 3, 5, 10], ["1", "2", "3", "5", "10"])
    ax.set_xlabel("network passes per chunk (teacher: batch 2B; student: batch B)", fontsize=9)
    ax.set_ylabel("success % (100 episodes per seed)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def latency_lines(ctx: Context) -> list[str]:
    folder = ctx.results / "few_pass" / "latency"
    runs = read_json_files(folder) if folder.is_dir() else []
    if not runs:
        return []
    ctx.use(runs)
    lines = []
    for r in runs:
        m = r["machine"]
        lines += [
            f"Per-chunk latency at batch 1, `{Path(r['_path']).name}` ({m['cpu_model']}, {m['cpu_cores']} cores, "
            f"{m['torch_threads']} threads; `{r['command']}`):",
            "",
            "| checkpoint | sampler | passes/chunk | batch/pass | median ms | p90 ms | x first row |",
            "|---|---|---|---|---|---|---|",
            *(
                f"| {x['name']} | {x['sampler']} | {x['passes_per_chunk']:g} | {x['batch_per_pass']} | "
                f"{x['median_ms']:.2f} | {x['p90_ms']:.2f} | {x['ratio_to_first']:.3f} |"
                for x in r["rows"]
            ),
            "",
        ]
    return lines


@section(52, HEADING)
def few_pass_section(ctx: Context) -> list[str]:
    root = ctx.results / "few_pass"
    body = _range_tables(
        ctx,
        root / "time_grids_validation",
        root / "students_validation",
        "Validation range (used to choose the time grid, the teacher's sampler for distillation and the student "
        "recipe)",
    )
    body += _range_tables(
        ctx,
        root / "validation_e300",
        root / "students_validation_e300",
        "Validation range, 300 episodes (training seed 0: the student recipes against each other and their teacher)",
    )
    body += _range_tables(ctx, root / "test", root / "students_test", "Test range (the choices above, reported)")
    body += latency_lines(ctx)
    if not body:
        return []
    return [
        "The state main job's checkpoints (`configs/pusht_state_cpu.json`, 3 training seeds) sampled with fewer "
        "network passes: Euler on a uniform grid, Euler on Dense-Jump's grid (`--policy.time_grid=jump`: n - 1 "
        "uniform steps up to `time_grid_jump`, one step to 1), and students distilled from the teacher's guided "
        "sampler into unguided steps (`tcfmp-distill`, guidance folded in: batch B per pass instead of 2B). "
        "Passes counted as velocity evaluations per chunk; batched CFG evaluates both branches in one pass of "
        "batch 2B. How it works and what was tried: [docs/few_pass.md](docs/few_pass.md).",
        "",
        *body,
    ]


def _cell(rows: dict, what: str, grid: str, steps: int) -> list[float]:
    return [
        e["pc_success"] for key, per_seed in rows.items() if key[:3] == (what, grid, steps) for e in per_seed.values()
    ]


@headline(52)
def few_pass_headline(ctx: Context) -> list[HeadlineRow]:
    root = ctx.results / "few_pass"
    teachers = read_json_files(root / "test") if (root / "test").is_dir() else []
    students = read_json_files(root / "students_test") if (root / "students_test").is_dir() else []
    rows = sampler_rows(teachers)
    rows.update(sampler_rows(students, students=True))
    ten, two = _cell(rows, "teacher", "uniform", 10), _cell(rows, "teacher", "jump:0.9", 2)
    if not ten or not two:
        return []
    result = (
        f"success %: 10 passes (Euler-10) {fmt_mean_std(spread(ten))}, 2 passes (Euler-2, jump grid) "
        f"{fmt_mean_std(spread(two))} ({len(two)} training seeds)"
    )
    for label in sorted({key[0] for key in rows if key[0] != "teacher"}):
        for steps in (1, 2):
            cell = _cell(rows, label, "uniform", steps)
            if cell:
                passes = "1 pass" if steps == 1 else f"{steps} passes of batch B"
                result += (
                    f"; {passes} ({steps}-step student of `tcfmp-distill`) {fmt_mean_std(spread(cell))} "
                    f"({len(cell)} seed{'s' if len(cell) > 1 else ''})"
                )
    return [
        HeadlineRow(
            52,
            "Few-pass sampling, state PushT (the main job's checkpoints)",
            result,
            "100 episodes per cell and seed, env seeds 100000-100099 (test range); grid chosen on validation",
            "python experiments/sampler_sweep.py --checkpoint <ckpt> --train-seed S --time-grids jump:0.9 ...",
            HEADING,
        )
    ]
