"""BENCHMARKS.md's inference latency section, from `<results>/latency.json` (`python benchmarks/latency.py`) and
`<results>/latency_default.json` (`--default-only`: TC-FMP at its shipped defaults). Timing only: random
observations, no env, so no evaluation seeds. Registered with `report_sections`."""

from __future__ import annotations

import json
from pathlib import Path

from report_sections import Context, HeadlineRow, headline, section

HEADING = "Inference latency"
DEFAULT_COMMAND = "python benchmarks/latency.py --default-only"

LATENCY_COLUMNS = (
    "name",
    "method",
    "size",
    "solver",
    "steps",
    "passes_per_chunk",
    "median_ms",
    "p90_ms",
    "ratio_to_ddpm100",
)


def latency_table(path: Path) -> list[str]:
    """The rows of `latency.json`, the TC-FMP ratios and the training throughput (under the section's heading)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        return [f"`{path.name}` could not be read: {err}", ""]
    rows = data.get("rows", []) if isinstance(data, dict) else data
    rows = [r for r in rows if isinstance(r, dict)]
    lines = []
    if isinstance(data, dict):
        for key in ("command", "machine", "description"):
            if key in data:
                value = data[key] if isinstance(data[key], str) else json.dumps(data[key])
                lines += [f"{key}: `{value}`", ""]
    if not rows:
        return [*lines, "No rows.", ""]
    cols = [c for c in LATENCY_COLUMNS if any(c in r for r in rows)]
    cols += [c for r in rows for c in r if c not in cols and not isinstance(r[c], (dict, list))]
    cols = list(dict.fromkeys(cols))

    def cell(v) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1 else f"{v:.2f}"
        return str(v)

    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r.get(c)) for c in cols) + " |" for r in rows]
    lines += ["", f"From `{path.as_posix()}` (written by `benchmarks/latency.py`).", ""]
    lines += latency_ratios(rows)
    training = data.get("training") if isinstance(data, dict) else None
    if training:
        lines += [
            "Training throughput (same run, image config, random batch already in memory; median of the timed "
            "forward + backward + AdamW steps after one warm-up step):",
            "",
            "| method | down_dims | batch | s / step | samples / s |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {t.get('method')} | {t.get('down_dims')} | {t.get('batch_size')} | "
            f"{t.get('step_s', float('nan')):.2f} | {t.get('samples_per_s', float('nan')):.1f} |"
            for t in training
        ]
        lines.append("")
    return lines


def latency_ratios(rows: list[dict]) -> list[str]:
    """TC-FMP (Heun + CFG) per-chunk time against DDPM-100 and against FMP Euler at equal steps."""
    out = []
    for size in dict.fromkeys(r.get("size") for r in rows if r.get("size")):
        sized = [r for r in rows if r.get("size") == size and "median_ms" in r]
        ddpm = next((r for r in sized if r.get("method") == "diffusion" and r.get("steps") == 100), None)
        fmp = {r["steps"]: r for r in sized if r.get("method") == "fmp"}
        for r in sized:
            if r.get("method") != "tcfmp" or r.get("solver") != "heun":
                continue
            ref = fmp.get(r.get("steps"))
            out.append(
                f"| {size} | {r['name']} | {r['median_ms']:.1f} | "
                + (f"{r['median_ms'] / ddpm['median_ms']:.3f}" if ddpm else "not measured")
                + " | "
                + (
                    f"{ref['median_ms']:.1f} | {r['median_ms'] / ref['median_ms']:.2f}"
                    if ref
                    else "not measured | not measured"
                )
                + " |"
            )
    if not out:
        return []
    return [
        "TC-FMP per-chunk median against Diffusion Policy DDPM-100 and FMP Euler with the same number "
        "of steps, same size, same run:",
        "",
        "| size | TC-FMP | median ms | x DDPM-100 | FMP Euler, same steps, ms | x FMP |",
        "|---|---|---|---|---|---|",
        *out,
        "",
    ]


def load_default(results_dir: Path) -> dict | None:
    path = results_dir / "latency_default.json"
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def default_lines(data: dict) -> list[str]:
    """`latency_default.json`: TC-FMP's per-chunk time at its shipped defaults, and its training step."""
    r, m, t = data["row"], data.get("machine") or {}, data.get("training") or {}
    lines = [
        "### TC-FMP at its defaults",
        "",
        f"`{data.get('command', DEFAULT_COMMAND)}` (batch 1, PushT image config, widths {r.get('down_dims')}, "
        f"{r.get('params_M')} M parameters; {m.get('cpu', '?')}, {m.get('cores', '?')} cores, torch "
        f"{m.get('torch', '?')}, commit {str(m.get('git_commit', '?'))[:10]}):",
        "",
        "| sampler | network passes per chunk | batch per pass | median ms per chunk | p90 ms | chunks | "
        "training s / step (batch) |",
        "|---|---|---|---|---|---|---|",
        f"| {r['name']} | {r.get('passes_per_chunk', 0):g} | {r.get('batch_per_pass', '?')} | "
        f"{r['median_ms']:.1f} | {r.get('p90_ms', float('nan')):.1f} | {r.get('chunks', '?')} | "
        f"{t.get('step_s', float('nan')):.2f} ({t.get('batch_size', '?')}) |",
        "",
    ]
    return lines


@section(50, HEADING)
def latency_section(ctx: Context) -> list[str]:
    lines = [
        "Timing only: random observations (torch seed 0) fed to `predict_action_chunk`, no env and so no "
        "evaluation seeds; one machine per file, numbers comparable within a file only.",
        "",
    ]
    found = False
    default = load_default(ctx.results)
    if default is not None:
        ctx.use([ctx.results / "latency_default.json"])
        lines += default_lines(default)
        found = True
    path = ctx.results / "latency.json"
    if path.is_file():
        ctx.use([path])
        lines += ["### Every sampler, one run", "", *latency_table(path)]
        found = True
    return lines if found else []


@headline(50)
def latency_headline(ctx: Context) -> list[HeadlineRow]:
    data = load_default(ctx.results)
    if data is None:
        return []
    r, m = data["row"], data.get("machine") or {}
    return [
        HeadlineRow(
            50,
            "Inference latency, TC-FMP's default sampler",
            f"{r['median_ms']:.1f} ms median per action chunk (p90 {r.get('p90_ms', float('nan')):.1f} ms), "
            f"{r['name'].removeprefix('TC-FMP defaults ').strip('()')}, batch 1",
            f"timing only, no env seeds; {m.get('cores', '?')}-core {m.get('cpu', 'CPU')}, image config",
            data.get("command", DEFAULT_COMMAND),
            HEADING,
        )
    ]
