"""BENCHMARKS.md's inference-delay section (`benchmarks/report_inference_delay.py`) from result files."""

import json

import report_inference_delay
from report_sections import Context

SEEDS = list(range(100000, 100100))


def _run(folder, name: str, success: dict, episodes: int = 100, max_delay: int = 0) -> None:
    cells = [
        {"delay": d, "mode": m, "pc_success": s, "avg_max_reward": s / 100, "eval_ep_s": 0.4, "seeds": SEEDS}
        for (d, m), s in success.items()
    ]
    result = {
        "benchmark": "inference_delay",
        "budget": {"episodes": episodes, "start_seed": 100000, "episode_length": 300},
        "policy_config": {"rtc_prefix_max_delay": max_delay} if max_delay else {},
        "rtc_method": "action_prefix" if max_delay else "guided",
        "cells": cells,
        "latency": {"chunks": 50, "plain_ms_median": 50.0, "rtc_ms_median": 51.0, "rtc_extra_pct": 2.0},
        "machine": {"cpu_model": "Some CPU"},
    }
    (folder / f"{name}.json").write_text(json.dumps(result))


def test_cells_over_training_seeds_against_d0_and_naive(tmp_path):
    folder = tmp_path / "inference_delay"
    folder.mkdir()
    _run(folder, "state_seed0", {(0, "sync"): 70.0, (2, "naive"): 60.0, (2, "rtc"): 50.0})
    _run(folder, "state_seed1", {(0, "sync"): 72.0, (2, "naive"): 64.0, (2, "rtc"): 48.0})
    _run(folder, "quick", {(0, "sync"): 0.0}, episodes=2)  # a smoke run: not counted
    ctx = Context(tmp_path, tmp_path / "BENCHMARKS.md")
    lines = report_inference_delay.inference_delay_section(ctx)
    rows = [line for line in lines if line.startswith(("| 0 |", "| 2 |"))]
    assert rows[0] == "| 0 | synchronous (the env waits) | 71.0 ± 1.4 | 71.0 ± 1.4 |  | 2 |"
    assert rows[1].startswith("| 2 | naive switching | 62.0 ± 2.8 | 62.0 ± 2.8 | -9.0 ± 2.2 (")
    assert rows[2].startswith("| 2 | RTC | 49.0 ± 1.4 |") and len(rows) == 3
    assert any(line.startswith("RTC - naive switching, success points: d = 2: -13.0 ±") for line in lines)
    assert any("100000-100099 (test range)" in line for line in lines)
    assert "| `state_seed0` | 50.0 | 51.0 | +2.0 % | Some CPU |" in lines
    assert len(ctx.used) == 2
    assert report_inference_delay.inference_delay_section(Context(tmp_path / "none", tmp_path / "B.md")) == []


def test_action_conditioned_runs_get_their_own_table(tmp_path):
    folder = tmp_path / "inference_delay"
    (folder / "action_prefix").mkdir(parents=True)
    _run(folder, "state_seed0", {(0, "sync"): 70.0, (2, "naive"): 60.0, (2, "rtc"): 50.0})
    for s, rtc in ((0, 72.0), (1, 70.0)):
        _run(folder / "action_prefix", f"prefix4_seed{s}", {(0, "sync"): 74.0, (2, "rtc"): rtc}, max_delay=4)
    ctx = Context(tmp_path, tmp_path / "BENCHMARKS.md")
    lines = report_inference_delay.inference_delay_section(ctx)
    guided, prefixed = (
        lines.index("#### Guided RTC (the main job's checkpoints)"),
        lines.index("#### RTC by action conditioning"),
    )
    assert guided < prefixed
    assert any("--policy.rtc_prefix_max_delay=4" in line for line in lines[prefixed:])
    rows = [line for line in lines[prefixed:] if line.startswith("| 2 | RTC |")]
    assert rows == [rows[0]] and rows[0].startswith("| 2 | RTC | 71.0 ± 1.4 |")
    assert len(ctx.used) == 3


def test_replacement_runs_get_their_own_subsection_test_range_before_validation(tmp_path):
    """`replacement/` (test range, one file per training seed) gets a table over seeds, `replacement/validation/`
    its rows labelled by schedule; the guided table above counts neither."""
    folder = tmp_path / "inference_delay"
    (folder / "replacement" / "validation").mkdir(parents=True)
    _run(folder, "state_seed0", {(0, "sync"): 70.0, (2, "naive"): 60.0, (2, "rtc"): 50.0})
    for s, rtc in ((1, 66.0), (2, 62.0)):
        _run(folder / "replacement", f"para_std_seed{s}", {(0, "sync"): 70.0, (2, "naive"): 60.0, (2, "rtc"): rtc})
        run = json.loads((folder / "replacement" / f"para_std_seed{s}.json").read_text())
        run["rtc"] = {"prefix_attention_schedule": "ZEROS", "max_guidance_weight": 10.0, "inpainting": "replacement"}
        run["checkpoint"] = f"/runs/para_std_seed{s}/train/checkpoints/last/pretrained_model"
        (folder / "replacement" / f"para_std_seed{s}.json").write_text(json.dumps(run))
    _run(folder / "replacement" / "validation", "replacement_zeros", {(2, "rtc"): 51.0})
    val = json.loads((folder / "replacement" / "validation" / "replacement_zeros.json").read_text())
    val["rtc"] = {"prefix_attention_schedule": "ZEROS", "max_guidance_weight": 10.0, "inpainting": "replacement"}
    val["checkpoint"] = "/runs/para_std_seed1/train/checkpoints/last/pretrained_model"
    (folder / "replacement" / "validation" / "replacement_zeros.json").write_text(json.dumps(val))
    (folder / "replacement" / "main_job").mkdir()
    _run(folder / "replacement" / "main_job", "state_seed0", {(0, "sync"): 70.0, (2, "naive"): 66.0, (2, "rtc"): 68.0})
    lines = report_inference_delay.inference_delay_section(Context(tmp_path, tmp_path / "BENCHMARKS.md"))
    start = lines.index("#### RTC by replacement")
    main_job = next(i for i, line in enumerate(lines) if line.startswith("On the main job's own checkpoints"))
    assert lines[main_job + 2].startswith("Runs: `state_seed0`;")
    assert "| 2 | RTC | 68.0 |" in "\n".join(lines[main_job:])
    guided_rtc = [line for line in lines[:start] if line.startswith("| 2 | RTC |")]
    assert guided_rtc == [guided_rtc[0]] and guided_rtc[0].startswith("| 2 | RTC | 50.0 |")
    test_rows = [line for line in lines[start:] if line.startswith("| 2 | RTC | 64.0 ± 2.8 |")]
    val_rows = [line for line in lines[start:] if "replacement, ZEROS weights | 51.0 |" in line]
    assert len(test_rows) == 1 and len(val_rows) == 1
    assert lines.index(test_rows[0]) < main_job < lines.index(val_rows[0])
    caption = next(line for line in lines[start:] if line.startswith("On the test range"))
    assert "(ZEROS; `para_std_seed1` is the checkpoint it was chosen on" in caption
    assert "--rtc-schedule ZEROS`" in caption
