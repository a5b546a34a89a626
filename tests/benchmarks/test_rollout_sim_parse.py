"""benchmarks/rollout_sim.py reads LeRobot's cadence summary (the lines of a recorded lerobot-rollout run)."""

import json

from benchmark_helpers import REPO_ROOT
from rollout_sim import parse_summary


def test_the_summary_lines_of_a_recorded_run_parse_to_its_numbers():
    recorded = json.loads((REPO_ROOT / "benchmarks/results/image_recipe/rollout/seed0_sync.json").read_text())
    numbers = parse_summary("\n".join("  " + line for line in recorded["summary_lines"]))
    assert numbers["effective_hz"] == 9.75 and numbers["budget_ms"] == 100.0
    assert (numbers["ticks_over_budget"], numbers["ticks_judged"]) == (13, 292)
    assert (numbers["work_mean_ms"], numbers["work_worst_ms"]) == (14.9, 113.9)
    assert numbers["steps"]["infer"] == {"mean_ms": 13.62, "worst_ms": 651.46, "calls": 293}
    assert parse_summary("no summary here") == {}
