"""The insertion predictability diagnostic: history stacking, the ridge fit, a tiny run and its report table."""

import json
import sys
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))

import insertion_predictability as ip  # noqa: E402
import report_insertion  # noqa: E402


def test_stack_history_pads_each_episode_with_its_first_row():
    x = np.arange(5, dtype=float)[:, None]  # rows 0..4; episodes [0, 0, 0, 1, 1]
    got = ip.stack_history(x, np.array([0, 0, 0, 1, 1]), 3)
    np.testing.assert_array_equal(got, [[0, 0, 0], [0, 0, 1], [0, 1, 2], [3, 3, 3], [3, 3, 4]])


def test_ridge_recovers_an_exact_linear_map():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(500, 4))
    w_true = rng.normal(size=(4, 2))
    y = x @ w_true + np.array([0.5, -1.0])
    w = ip.ridge_fit(x, y, ridge=1e-9)
    np.testing.assert_allclose(ip.ridge_predict(w, x), y, atol=1e-6)


def test_tiny_run_writes_rows_and_the_report_renders_them(tmp_path):
    assert ip.main(["--noise", "low", "--episodes", "3", "--test-episodes", "1", "--histories", "1", "2",
                    "--episode-length", "15", "--out", str(tmp_path)]) == 0  # fmt: skip
    r = json.loads((tmp_path / "insertion" / "predictability_low.json").read_text())
    assert r["frames"] == 45 and r["noise"] == "low"
    # 15 steps never leave the carry: one phase x 3 observation kinds x 2 histories.
    assert {(x["source"], x["n_obs_steps"], x["phase"]) for x in r["rows"]} == {
        (s, h, "carry") for s in ip.SOURCES for h in (1, 2)
    }
    for row in r["rows"]:
        assert row["test_frames"] == 15 and len(row["dp_abs_err_mm_xyz"]) == 3
        assert all(v >= 0 for v in row["dp_abs_err_mm_xyz"]) and row["dp_abs_mm"] > 0
    lines = report_insertion.predictability_table(tmp_path)
    assert sum(line.startswith("| carry |") for line in lines) == 6
    assert report_insertion.predictability_table(tmp_path / "none") == []
