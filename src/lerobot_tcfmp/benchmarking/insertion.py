"""The bimanual insertion comparison (TC-FMP paper, Table II): its noise levels and normalised return
(docs/bimanual_insertion.md), shared by `benchmarks/insertion_comparison.py`, `benchmarks/insertion_reference.py`
and the report (`benchmarks/report_insertion.py`)."""

from __future__ import annotations

import statistics

NOISES = ("low", "high")


def normalised_return(returns: list[float], seeds: list[int], reference: dict) -> float | None:
    """100 x (mean return - do-nothing mean) / (expert mean - do-nothing mean), both references taken on
    `seeds` (the policy's evaluation seeds); None if the reference does not cover them or the episode
    length differs from the one in `reference` (callers check that)."""
    index = {s: i for i, s in enumerate(reference["seeds"])}
    if not seeds or any(s not in index for s in seeds):
        return None
    zero = statistics.fmean(reference["do_nothing"]["returns"][index[s]] for s in seeds)
    best = statistics.fmean(reference["expert"]["returns"][index[s]] for s in seeds)
    if best <= zero:
        raise ValueError(f"expert mean return {best:.2f} is not above the do-nothing one {zero:.2f}")
    return 100.0 * (statistics.fmean(returns) - zero) / (best - zero)
