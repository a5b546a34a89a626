"""The few-pass section renders each range's teacher samplers and students (mean ± std over training seeds, their
passes and seed range) and the latency pairs from result files, and nothing without them."""

import json

import report_few_pass
from report_sections import Context


def _write(path, data):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


def _entry(steps, success, grid="uniform", w=5.0):
    return {
        "steps": steps, "guidance_scale": w, "time_grid": grid, "pc_success": success, "avg_max_reward": 0.9,
        "velocity_evaluations": steps, "cfg_batch_factor": 2 if w != 1.0 else 1,
    }  # fmt: skip


def test_the_section_reads_the_sweeps_the_students_and_the_latency(tmp_path):
    ctx = Context(results=tmp_path, out=tmp_path / "BENCHMARKS.md")
    assert report_few_pass.few_pass_section(ctx) == []
    root = tmp_path / "few_pass"
    for seed, (a, b) in enumerate(((70.0, 72.0), (74.0, 70.0))):
        _write(
            root / "time_grids_validation" / f"seed{seed}.json",
            {"train_seed": seed, "start_seed": 200000, "episodes": 100, "label": "pusht_state_cpu",
             "entries": {"euler-10": _entry(10, a), "euler-2-jump": _entry(2, b, "jump:0.9")}},
        )  # fmt: skip
        _write(
            root / "students_test" / f"j09_seed{seed}.json",
            {"train_seed": seed, "start_seed": 100000, "episodes": 100, "label": "j09",
             "entries": {"euler-1-w1": _entry(1, 60.0 + seed, w=1.0)}},
        )  # fmt: skip
    machine = {"cpu_model": "CPU X", "cpu_cores": 2, "torch_threads": 2}
    rows = [
        {"name": "teacher", "sampler": "euler-10, w=5", "passes_per_chunk": 10, "batch_per_pass": 2,
         "median_ms": 20.0, "p90_ms": 25.0, "ratio_to_first": 1.0},
        {"name": "student", "sampler": "euler-1, w=1", "passes_per_chunk": 1, "batch_per_pass": 1,
         "median_ms": 2.0, "p90_ms": 2.5, "ratio_to_first": 0.1},
    ]  # fmt: skip
    _write(root / "latency" / "state.json", {"machine": machine, "rows": rows, "command": "python latency.py"})
    text = "\n".join(report_few_pass.few_pass_section(ctx))
    assert (
        "| teacher (the main job's checkpoint) | Euler-10, w = 5 | uniform | 10 (batch 2B) | 72.0 ± 2.8 (70, 74)"
        in text
    )
    assert "| Euler-2, w = 5 | jump:0.9 | 2 (batch 2B) | 71.0 ± 1.4 (72, 70) |" in text
    assert "| student `j09` | Euler-1, w = 1 | uniform | 1 (batch B) | 60.5 ± 0.7 (60, 61) |" in text
    assert "200000-200099 (validation range)" in text and "100000-100099 (test range)" in text
    assert "| student | euler-1, w=1 | 1 | 1 | 2.00 | 2.50 | 0.100 |" in text
    # the success-vs-passes plot of the validation range (the test range has no teacher sweep here)
    plot = root / "success_vs_passes_time_grids_validation.png"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({plot.name}" not in text
    assert "](few_pass/success_vs_passes_time_grids_validation.png)" in text
    assert not (root / "success_vs_passes_test.png").exists()
    # the validation tables come before the test tables
    assert text.index("(validation range)") < text.index("(test range)")
