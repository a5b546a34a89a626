"""The inference latency section of BENCHMARKS.md, from `<results>/latency.json` (`benchmarks/latency.py`).
Called by `report.py`."""

from __future__ import annotations

import json
from pathlib import Path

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
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        return ["## Inference latency", "", f"`{path.name}` could not be read: {err}", ""]
    rows = data.get("rows", []) if isinstance(data, dict) else data
    rows = [r for r in rows if isinstance(r, dict)]
    lines = ["## Inference latency", ""]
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
