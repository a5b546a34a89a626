"""The bimanual insertion comparison (TC-FMP paper, Table II): its noise levels and normalised return
(docs/bimanual_insertion.md), shared by `benchmarks/insertion_comparison.py`, `benchmarks/insertion_reference.py`
and the report (`benchmarks/report_insertion.py`)."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

NOISES = ("low", "high")


def reference_mean(reference: dict, policy: str, field: str, seeds: list[int]) -> float | None:
    """Mean of `reference[policy][field]` ("do_nothing" / "expert"; "returns" / "successes") over `seeds`; None if
    `seeds` is empty or the reference does not cover every one of them."""
    index = {s: i for i, s in enumerate(reference["seeds"])}
    if not seeds or any(s not in index for s in seeds):
        return None
    return statistics.fmean(reference[policy][field][index[s]] for s in seeds)


def normalised_return(returns: list[float], seeds: list[int], reference: dict) -> float | None:
    """100 x (mean return - do-nothing mean) / (expert mean - do-nothing mean), both references taken on
    `seeds` (the policy's evaluation seeds); None if the reference does not cover them or the episode
    length differs from the one in `reference` (callers check that)."""
    zero = reference_mean(reference, "do_nothing", "returns", seeds)
    best = reference_mean(reference, "expert", "returns", seeds)
    if zero is None or best is None:
        return None
    if best <= zero:
        raise ValueError(f"expert mean return {best:.2f} is not above the do-nothing one {zero:.2f}")
    return 100.0 * (statistics.fmean(returns) - zero) / (best - zero)


def load_comparison_run(path: Path) -> tuple[dict, Path]:
    """(result, training data root) of a complete `insertion_comparison.py` result file; SystemExit naming the
    problem if it is not one or its training data is gone."""
    run = json.loads(Path(path).read_text())
    if run.get("benchmark") != "insertion_comparison" or not run.get("complete"):
        raise SystemExit(f"{path} is not a complete insertion_comparison.py result")
    data = run["data"]
    root = Path(data["train_data"]["root"] if data.get("train_data") else data["dataset_root"])
    if not (root / "meta/info.json").is_file():
        raise SystemExit(f"the run's training data {root} is gone: record it again with the run's command")
    return run, root


def checkpoint_obs_type(pretrained_dir: Path) -> str:
    """The insertion env's `obs_type` a checkpoint needs: "environment_state_agent_pos" when its policy takes
    `observation.environment_state` (LeRobot's diffusion, trained on the state copied there), else "state"."""
    features = json.loads((Path(pretrained_dir) / "config.json").read_text()).get("input_features") or {}
    return "environment_state_agent_pos" if "observation.environment_state" in features else "state"
