"""benchmarks/rollout_sim.py reads LeRobot's cadence summary (the lines of a recorded lerobot-rollout run) and passes
other flags on to lerobot-rollout."""

import json

import pytest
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


def test_other_flags_go_to_lerobot_rollout_unchanged_and_a_bare_word_is_refused():
    from rollout_sim import build_parser, rollout_command

    argv = ["--checkpoint", "ck", "--env", "bimanual_insertion", "--fps", "50", "--inference", "rtc", "--out", "o.json"]
    args, extra = build_parser().parse_known_args([*argv, "--inference.queue_threshold=20"])
    cmd = rollout_command(args, extra)
    assert cmd[-1] == "--inference.queue_threshold=20" and "--inference.type=rtc" in cmd and "--fps=50" in cmd
    assert not any(c.startswith("--rename_map") for c in cmd)  # the insertion env needs none
    args, extra = build_parser().parse_known_args([*argv, "stray"])
    with pytest.raises(SystemExit, match=r"'stray'.*--name=value"):
        rollout_command(args, extra)
