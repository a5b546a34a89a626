"""Statistics and method labels shared by the benchmark report's sections (`report_comparison.py`,
`report_insertion.py`).

"mean of 5 best" = mean of the 5 highest checkpoint values (the TC-FMP paper's metric; every checkpoint
if there are fewer); across training seeds: mean ± sample std (ddof = 1) and min-max; differences of two
cells with Welch's standard error.
"""

from __future__ import annotations

import json
import logging
import statistics
from pathlib import Path

logger = logging.getLogger("report")

TOP_K = 5
# The methods of both comparisons (Table I and II), in table order, and their row labels.
METHOD_ORDER = ("diffusion", "fmp", "sfp", "tcfmp_p1", "tcfmp_p2", "tcfmp_p3", "tcfmp_p4")
METHOD_LABELS = {
    "diffusion": "Diffusion Policy (LeRobot `diffusion`)",
    "fmp": "Flow Matching Policy (FMP)",
    "sfp": "Streaming Flow Policy",
    "tcfmp_p1": "TC-FMP, P1",
    "tcfmp_p2": "TC-FMP, P2",
    "tcfmp_p3": "TC-FMP, P3",
    "tcfmp_p4": "TC-FMP, P4",
}


def load_finished_runs(folder: Path, pattern: str, include_quick: bool = False) -> list[dict]:
    """Finished result files `folder/<pattern>` (not *.partial.json, not unreadable, with checkpoints,
    `complete` unless absent, and no `--quick` run unless `include_quick`), each with its `_path`."""
    runs = []
    for path in sorted(folder.glob(pattern)):
        if path.name.endswith(".partial.json") or path.name.startswith("."):
            continue
        try:
            run = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            logger.warning("Skipping unreadable result %s: %s", path, err)
            continue
        if not run.get("checkpoints") or not run.get("complete", True):
            logger.warning("Skipping incomplete result %s", path)
            continue
        if run.get("quick") and not include_quick:
            continue
        run["_path"] = str(path)
        runs.append(run)
    return runs


def top_k_mean(values: list[float], k: int = TOP_K) -> float:
    """Mean of the k highest values (of all of them if there are fewer than k)."""
    best = sorted(values, reverse=True)[:k]
    return sum(best) / len(best)


def spread(values: list[float]) -> dict:
    return {
        "mean": statistics.fmean(values),
        "std": statistics.stdev(values) if len(values) > 1 else None,
        "min": min(values),
        "max": max(values),
        "n": len(values),
        "values": list(values),
    }


def difference(a: dict, b: dict) -> dict:
    """Difference of two cells' seed means, with the standard error of that difference
    (sqrt(s_a^2 / n_a + s_b^2 / n_b), Welch's form; None unless both cells have >= 2 seeds)."""
    diff = a["mean"] - b["mean"]
    se = None
    if a["std"] is not None and b["std"] is not None:
        se = (a["std"] ** 2 / a["n"] + b["std"] ** 2 / b["n"]) ** 0.5
    return {"diff": diff, "se": se}


def verdict(d: dict) -> str:
    if d["se"] is None:
        return "spread not measured (1 seed)"
    if d["se"] == 0:
        return "no spread" if d["diff"] == 0 else "differs (zero spread)"
    z = d["diff"] / d["se"]
    if abs(z) < 2:
        return f"within the spread ({z:+.1f} SE)"
    return f"{'higher' if z > 0 else 'lower'} ({z:+.1f} SE)"


def fmt_spread(s: dict, digits: int = 1) -> str:
    if s["n"] == 1:
        return f"{s['mean']:.{digits}f} (1 seed)"
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} ({s['min']:.{digits}f}-{s['max']:.{digits}f})"


def fmt_set(values: list) -> str:
    return "/".join(str(v) for v in values)
