"""Statistics and method labels shared by the benchmark report's sections (`report_comparison.py`,
`report_insertion.py`).

"mean of 5 best" = mean of the 5 highest checkpoint values (the TC-FMP paper's metric; every checkpoint
if there are fewer); across training seeds: mean ± sample std (ddof = 1) and min-max; differences of two
cells over the seeds both have, with Welch's standard error and a verdict against Student's t at Welch's
degrees of freedom (2 or 3 seeds per cell leave 1-4 degrees of freedom, where 2 SE is far from a 95 % bar).
A table holds one run per method and seed: `newest_per_seed` sets reruns apart.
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
    for run in read_json_files(folder, pattern):
        if not run.get("checkpoints") or not run.get("complete", True):
            logger.warning("Skipping incomplete result %s", run["_path"])
            continue
        if run.get("quick") and not include_quick:
            continue
        runs.append(run)
    return runs


def read_json_files(folder: Path, pattern: str = "*.json") -> list[dict]:
    """The readable JSON files `folder/<pattern>` (not *.partial.json, not hidden), sorted by path, each with its
    `_path`."""
    out = []
    for path in sorted(folder.glob(pattern)):
        if path.name.endswith(".partial.json") or path.name.startswith("."):
            continue
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            logger.warning("Skipping unreadable result %s: %s", path, err)
            continue
        data["_path"] = str(path)
        out.append(data)
    return out


PAPER_FILE = Path(__file__).resolve().parent / "paper_tcfmp.json"


def paper_numbers() -> dict:
    """The TC-FMP paper's Table I and II numbers as printed (`paper_tcfmp.json`: rows method -> [avg, max,
    rollout time]; Table II's per noise level) and its protocol."""
    return json.loads(PAPER_FILE.read_text())


def top_k_mean(values: list[float], k: int = TOP_K) -> float:
    """Mean of the k highest values (of all of them if there are fewer than k)."""
    best = sorted(values, reverse=True)[:k]
    return sum(best) / len(best)


def t_975(df: float) -> float:
    """The 0.975 quantile of Student's t at `df` (Welch's, fractional) degrees of freedom: the two-sided
    95 % bar in standard errors."""
    from scipy.stats import t

    if not df >= 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    return float(t.ppf(0.975, df))


def rerun_ranks(runs: list[dict]) -> list[int]:
    """Per run of `runs`, how many newer runs of its training seed there are (0: the seed's newest run).
    Newest by `created_utc`, then by file name."""

    def made(run: dict) -> tuple[str, str]:
        return str(run.get("created_utc") or ""), str(run.get("_path") or "")

    return [sum(o["seed"] == r["seed"] and made(o) > made(r) for o in runs) for r in runs]


def newest_per_seed(runs: list[dict]) -> tuple[list[dict], list[dict]]:
    """(the newest run of each training seed, the older reruns of a seed), both in `runs`' order: a table
    cell counts a seed once."""
    ranks = rerun_ranks(runs)
    return [r for r, k in zip(runs, ranks) if k == 0], [r for r, k in zip(runs, ranks) if k > 0]


def spread(values: list[float], seeds: list | None = None) -> dict:
    """Mean ± sample std, min-max of `values` (one per training seed; `seeds` in the same order, which
    lets `difference` compare cells on the seeds both have)."""
    if seeds is not None and len(seeds) != len(values):
        raise ValueError(f"{len(values)} values but {len(seeds)} seeds")
    return {
        "mean": statistics.fmean(values),
        "std": statistics.stdev(values) if len(values) > 1 else None,
        "min": min(values),
        "max": max(values),
        "n": len(values),
        "values": list(values),
        "seeds": None if seeds is None else list(seeds),
    }


def _on_seeds(cell: dict, seeds: list) -> dict:
    by_seed = dict(zip(cell["seeds"], cell["values"]))
    return spread([by_seed[s] for s in seeds], seeds)


def difference(a: dict, b: dict) -> dict:
    """Difference of two cells' seed means over the seeds both cells have (all of each where a cell does
    not record its seeds), with the standard error of that difference (sqrt(s_a^2 / n_a + s_b^2 / n_b),
    Welch's form) and Welch-Satterthwaite's degrees of freedom (None unless both sides have >= 2 seeds).
    `diff` is None when the cells share no seed."""
    seeds = None
    if a.get("seeds") is not None and b.get("seeds") is not None:
        seeds = sorted(set(a["seeds"]) & set(b["seeds"]))
        if not seeds:
            return {"diff": None, "se": None, "df": None, "seeds": []}
        a, b = _on_seeds(a, seeds), _on_seeds(b, seeds)
    diff = a["mean"] - b["mean"]
    se = df = None
    if a["std"] is not None and b["std"] is not None:
        va, vb = a["std"] ** 2 / a["n"], b["std"] ** 2 / b["n"]
        se = (va + vb) ** 0.5
        if se > 0:
            df = (va + vb) ** 2 / (va**2 / (a["n"] - 1) + vb**2 / (b["n"] - 1))
    return {"diff": diff, "se": se, "df": df, "seeds": seeds}


def verdict(d: dict) -> str:
    """Higher / lower when |diff| / SE exceeds Student's t (95 %, two-sided) at Welch's degrees of freedom,
    else "within the spread"."""
    if d["diff"] is None:
        return "no seed in common"
    if d["se"] is None:
        return "spread not measured (1 seed)"
    if d["se"] == 0:
        return "no spread" if d["diff"] == 0 else "differs (zero spread)"
    z, t = d["diff"] / d["se"], t_975(d["df"])
    if abs(z) < t:
        return f"within the spread ({z:+.1f} SE; 95 % needs {t:.1f} SE)"
    return f"{'higher' if z > 0 else 'lower'} ({z:+.1f} SE; 95 % needs {t:.1f} SE)"


def fmt_difference(d: dict, digits: int = 1) -> str:
    """ "+x.x ± se" (no ± with one seed; "no seed in common")."""
    if d["diff"] is None:
        return "no seed in common"
    se = "" if d["se"] is None else f" ± {d['se']:.{digits}f}"
    return f"{d['diff']:+.{digits}f}{se}"


def fmt_seeds(d: dict) -> str:
    return "all" if d["seeds"] is None else ", ".join(map(str, d["seeds"]))


def fmt_spread(s: dict, digits: int = 1) -> str:
    if s["n"] == 1:
        return f"{s['mean']:.{digits}f} (1 seed)"
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} ({s['min']:.{digits}f}-{s['max']:.{digits}f})"


def fmt_set(values: list) -> str:
    return "/".join(str(v) for v in values)


def fmt_mean_std(s: dict, digits: int = 1) -> str:
    """ "mean ± std" of a `spread` (the mean alone for one seed)."""
    return f"{s['mean']:.{digits}f}" if s["std"] is None else f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}"


def short_label(method: str) -> str:
    """DP, FMP, SFP, P1 ... P4."""
    return {"diffusion": "DP", "fmp": "FMP", "sfp": "SFP"}.get(method) or METHOD_LABELS[method].split(", ")[1]


def flipped_pairs(paper: dict[str, float], ours: dict[str, dict]) -> list[str]:
    """The pairs of methods (both in `paper` and `ours`) that the paper's numbers rank one way and our cells'
    means (`spread`s over training seeds) the other: "B - A <our difference ± SE> (<verdict>; paper <B - A>)",
    with A the one the paper ranks higher."""
    methods = sorted((m for m in paper if m in ours), key=lambda m: -paper[m])
    out = []
    for i, a in enumerate(methods):
        for b in methods[i + 1 :]:
            if paper[a] > paper[b] and ours[a]["mean"] < ours[b]["mean"]:
                d = difference(ours[b], ours[a])
                out.append(
                    f"{short_label(b)} - {short_label(a)} {fmt_difference(d)} ({verdict(d)}; paper "
                    f"{paper[b] - paper[a]:+.1f})"
                )
    return out


def ranking_lines(paper: dict[str, float], ours: dict[str, dict], what: str, ours_name: str = "ours") -> str:
    """One paragraph: both orders of the methods both have, and the pairs ranked the other way round."""
    methods = [m for m in paper if m in ours]
    flipped = flipped_pairs(paper, ours)
    n_pairs = len(methods) * (len(methods) - 1) // 2
    return (
        f"{what}: paper "
        + " > ".join(f"{short_label(m)} {paper[m]:.1f}" for m in sorted(methods, key=lambda m: -paper[m]))
        + f"; {ours_name} "
        + " > ".join(f"{short_label(m)} {ours[m]['mean']:.1f}" for m in sorted(methods, key=lambda m: -ours[m]["mean"]))
        + f". Ranked the other way round: {len(flipped)} of {n_pairs} pairs"
        + (": " + "; ".join(flipped) if flipped else "")
        + " (ours: first minus second over the seeds both have ± SE, with its verdict)."
    )
