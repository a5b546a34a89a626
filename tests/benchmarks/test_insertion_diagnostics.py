"""The insertion diagnostics without a learned model: where an episode ends (`insertion_failures.classify`)
and the open-loop expert (`benchmarks/insertion_open_loop.py`)."""

import json
import sys

import pytest
from benchmark_helpers import BENCH

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL)
from lerobot_tcfmp.benchmarking.insertion_failures import CLASSES, classify, summarize
from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

sys.path.insert(0, str(BENCH))
import insertion_open_loop as ol  # noqa: E402
import report_insertion  # noqa: E402


@pytest.mark.parametrize(
    ("args", "want"),
    [
        ((True, None, 0.0, 0.0), "success"),
        ((False, "MuJoCo warning", 0.0, 0.0), "physics failure"),
        ((False, None, 0.05, 0.0), "away from the pegs"),
        ((False, None, 0.004, 0.024), "above the pegs"),
        ((False, None, 0.004, 0.010), "on the pegs, not seated"),
    ],
)
def test_classify_names_the_end_state(args, want):
    assert classify(*args) == want


def test_summarize_counts_every_class_and_the_failures_that_were_once_captured():
    eps = [
        {"success": True, "failure": None, "xy_mm": [9.0, 1.0], "height_mm": [40.0, 0.2], "slip_mm": 30.0},
        {"success": False, "failure": None, "xy_mm": [9.0, 2.0, 5.0], "height_mm": [40, 30, 24], "slip_mm": 10.0},
        {"success": False, "failure": None, "xy_mm": [30.0, 20.0], "height_mm": [40.0, 5.0], "slip_mm": 50.0},
    ]
    s = summarize(eps)
    assert [e["end"] for e in eps] == ["success", "above the pegs", "away from the pegs"]
    assert list(s["counts"]) == list(CLASSES) and sum(s["counts"].values()) == 3
    assert s["failed_ever_captured"] == 1 and s["failed_median_end_xy_mm"] == pytest.approx(12.5)
    assert s["median_steps_success"] == 2 and s["median_slip_mm"] == {"success": 30.0, "failure": 30.0}
    assert s["failed_never_near"] == 0  # both failures came within 30 mm of their holes
    far = {"success": False, "failure": None, "xy_mm": [400.0, 31.0], "height_mm": [60.0, 55.0], "slip_mm": 5.0}
    assert summarize([*eps, far])["failed_never_near"] == 1  # this one's carry never got there
    assert s["failed_lost_grasp"] == 0 and s["lost_grasp_in_carry"] is None  # no slide past 200 mm, no trace


def test_summarize_tells_a_grasp_lost_in_the_carry_from_one_lost_over_the_pegs():
    def failed(xy, slip):
        return {
            "success": False,
            "failure": None,
            "xy_mm": xy,
            "height_mm": [60.0] * len(xy),
            "slip_trace_mm": slip,
            "slip_mm": slip[-1],
        }

    eps = [
        failed([400.0, 300.0, 100.0], [10.0, 250.0, 600.0]),  # dropped mid-carry, never near
        failed([400.0, 20.0, 25.0], [10.0, 30.0, 500.0]),  # came within 30 mm, then lost it
        failed([400.0, 20.0, 25.0], [10.0, 300.0, 150.0]),  # passed 200 mm, then slid back: still lost
        failed([400.0, 20.0, 25.0], [10.0, 30.0, 40.0]),  # held
    ]
    s = summarize(eps)
    assert s["failed_lost_grasp"] == 3 and s["lost_grasp_in_carry"] == 1


def test_open_loop_with_k_1_is_the_expert_and_the_report_renders(tmp_path):
    """k = 1 re-plans every step: the same actions, length and success as the expert driving the env."""
    env = BimanualInsertionEnv(obs_type="state", noise="low")
    expert, n = InsertionExpert(), 0
    env.reset(seed=100000)
    while n < 300:
        _, _, terminated, _, info = env.step(env.clip_action(expert.act(env)))
        n += 1
        if terminated:
            break
    want = {"seed": 100000, "success": bool(info["is_success"]), "steps": n}
    assert ol.open_loop_episode(env, InsertionExpert(), 1, 100000, 300) == want
    assert ol.main(["--noise", "low", "--chunks", "1", "8", "--episodes", "1", "--max-steps", "20",
                    "--out", str(tmp_path)]) == 0  # fmt: skip
    r = json.loads((tmp_path / "insertion" / "open_loop.json").read_text())
    assert [(row["k"], row["episodes"], row["successes"]) for row in r["rows"]] == [(1, 1, 0), (8, 1, 0)]
    lines = report_insertion.open_loop_table(tmp_path)
    assert "| low | 0 / 1 | 0 / 1 |" in lines


def test_failures_reference_row_of_the_scripted_expert(tmp_path):
    import insertion_failures as fl

    argv = ["--checkpoint", "expert", "--name", "expert", "--episodes", "2", "--out", str(tmp_path)]
    assert fl.main(argv) == 0
    r = json.loads((tmp_path / "insertion" / "failures" / "expert.json").read_text())
    assert r["pc_success"] == 100.0 and r["summary"]["counts"]["success"] == 2
    assert [e["seed"] for e in r["per_episode"]] == [100000, 100001]
    assert all(e["end"] == "success" and e["height_mm"][-1] < 0.5 for e in r["per_episode"])
    assert "| expert | low | none | 2 | 2 |" in "\n".join(report_insertion.failures_table(tmp_path))
