"""BENCHMARKS.md's section on few-pass sampling (issue 44): inference time grids and distilled students on the
state PushT main job's checkpoints. Reads `<results>/few_pass/`:

- `time_grids_validation/seed<S>.json`, `test/seed<S>.json`: `experiments/sampler_sweep.py` on each training
  seed's checkpoint (validation seeds 200000-, test seeds 100000-);
- `students_validation/<label>_seed<S>.json`, `students_test/<label>_seed<S>.json`: the same script on each
  distilled student (`tcfmp-distill`);
- `latency/*.json`: `benchmarks/latency.py --checkpoints` (a teacher, its samplers and its student).

Registered with `report_sections`."""

from __future__ import annotations

import re
import statistics
from collections import defaultdict
from pathlib import Path

from report_sections import Context, section, seed_range
from report_stats import fmt_mean_std, read_json_files, spread

HEADING = "Few-pass sampling"
STUDENT_FILE = re.compile(r"(?P<label>.+)_seed(?P<seed>\d+)\.json$")


def _grid_name(entry: dict) -> str:
    cfg_grid = entry.get("time_grid", "uniform")
    return cfg_grid if cfg_grid else "uniform"


def sampler_rows(runs: list[dict], students: bool = False) -> dict[tuple, dict[int, dict]]:
    """(what, grid, steps, w) -> {training seed: entry} over sweep files (students: `what` is the file's label)."""
    rows: dict[tuple, dict[int, dict]] = defaultdict(dict)
    for run in runs:
        what = run.get("label") if students else "teacher"
        for entry in run["entries"].values():
            key = (what, _grid_name(entry), entry["steps"], entry["guidance_scale"])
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
    return [f"**{what}**", "", *table(rows, first["start_seed"], first["episodes"]), ""]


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
