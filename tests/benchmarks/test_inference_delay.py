"""benchmarks/inference_delay.py: the simulated inference delay executes exactly the actions it should, passes
RTC the previous chunk's leftover, and the runner writes a resumable result file (quick mode)."""

import json
import sys
from types import SimpleNamespace

import pytest
import report_inference_delay
import torch
from benchmark_helpers import BENCH, quick_comparison_checkpoint, run_script
from inference_delay import DelayedChunks, cells

H_O, H_P, H_A = 2, 16, 8


class FakePolicy:
    """Chunks whose action k planned at step s is the number 100 s + k; records each call."""

    def __init__(self):
        self.config = SimpleNamespace(n_obs_steps=H_O, n_action_steps=H_A)
        self.executable_steps = H_P - H_O + 1
        self.calls, self.step = [], 0

    def reset(self):
        self.resets = getattr(self, "resets", 0) + 1

    def predict_action_chunk(self, batch, **kwargs):
        assert batch["observation.state"].shape == (1, H_O, 2)  # the stacked history, (B, S, D)
        planned_at = int(batch["observation.state"][0, -1, 0])
        self.calls.append((planned_at, kwargs))
        k = torch.arange(self.executable_steps, dtype=torch.float32)
        return (100 * planned_at + k).reshape(1, -1, 1)


def _run(
    delay: int, mode: str, steps: int = 3 * H_A, n_action_steps: int | None = None
) -> tuple[list[int], FakePolicy]:
    policy = FakePolicy()
    runner = DelayedChunks(policy, delay, mode, n_action_steps=n_action_steps)
    runner.attach()
    policy.reset()
    executed = [
        int(policy.select_action({"observation.state": torch.full((1, 2), float(t))})[0, 0]) for t in range(steps)
    ]
    return executed, policy


def test_sync_is_the_receding_horizon():
    executed, policy = _run(0, "sync")
    assert executed == [100 * (t - t % H_A) + t % H_A for t in range(3 * H_A)]
    assert [c[0] for c in policy.calls] == [0, 8, 16] and all(c[1] == {} for c in policy.calls)


@pytest.mark.parametrize("mode", ["naive", "rtc"])
def test_a_delayed_chunk_runs_the_old_chunk_meanwhile_then_switches_at_its_index_d(mode):
    d = 2
    executed, policy = _run(d, mode)
    # steps 0-7: the first chunk (planned at 0, synchronously); 8-9: still its actions 8, 9; 10-15: the chunk
    # planned at 8 from its index 2 (its action for step 10); 16-17: that chunk's 8, 9; 18-23: the one from 16.
    want = list(range(8)) + [8, 9] + [800 + k for k in range(2, 8)] + [808, 809] + [1600 + k for k in range(2, 8)]
    assert executed == want
    assert [c[0] for c in policy.calls] == [0, 8, 16]
    if mode == "naive":
        assert all(c[1] == {} for c in policy.calls)
    else:
        first, second = policy.calls[1][1], policy.calls[2][1]
        assert first["inference_delay"] == second["inference_delay"] == d
        torch.testing.assert_close(first["prev_chunk_left_over"][0, :, 0], torch.arange(8, 15, dtype=torch.float32))
        torch.testing.assert_close(second["prev_chunk_left_over"][0, :, 0], 800 + torch.arange(8, 15.0))


def test_another_execution_horizon_plans_every_h_a_steps():
    """H_a = d = 4: each chunk is asked for as soon as the previous one arrives and runs from its index 4 to 7."""
    executed, policy = _run(4, "rtc", steps=16, n_action_steps=4)
    want = list(range(8)) + [400 + k for k in range(4, 8)] + [800 + k for k in range(4, 8)]
    assert executed == want
    assert [c[0] for c in policy.calls] == [0, 4, 8, 12]
    torch.testing.assert_close(policy.calls[2][1]["prev_chunk_left_over"][0, :, 0], 400 + torch.arange(4, 15.0))
    assert policy.config.n_action_steps == 4
    with pytest.raises(ValueError, match=r"must be in \[0, 11\]"):
        DelayedChunks(FakePolicy(), 12, "rtc", n_action_steps=4)
    with pytest.raises(ValueError, match="n_action_steps 16"):
        DelayedChunks(FakePolicy(), 0, "sync", n_action_steps=16)


def test_a_reset_starts_the_episode_synchronously_again():
    policy = FakePolicy()
    runner = DelayedChunks(policy, 2, "rtc")
    runner.attach()
    for t in range(10):
        policy.select_action({"observation.state": torch.full((1, 2), float(t))})
    policy.reset()
    assert int(policy.select_action({"observation.state": torch.full((1, 2), 50.0)})[0, 0]) == 5000
    assert policy.calls[-1] == (50, {}) and policy.resets == 2


def test_impossible_delays_and_modes_are_refused():
    with pytest.raises(ValueError, match=r"must be in \[0, 7\]"):
        DelayedChunks(FakePolicy(), 8, "rtc")
    with pytest.raises(ValueError, match="d = 0"):
        DelayedChunks(FakePolicy(), 2, "sync")
    with pytest.raises(ValueError, match="mode must be one of"):
        DelayedChunks(FakePolicy(), 2, "fast")
    assert cells([0, 2]) == [(0, "sync"), (2, "naive"), (2, "rtc")]


def test_the_runner_end_to_end_on_a_quick_checkpoint(tmp_path):
    """A quick FMP run (pusht_comparison.py --quick), then every cell of two delays on 2 episodes, the chunk
    timing, and a rerun that finds every cell done."""
    out = tmp_path / "results"
    ckpt = quick_comparison_checkpoint(tmp_path, "fmp")
    cmd = [sys.executable, BENCH / "inference_delay.py", "--checkpoint", ckpt, "--name", "quick", "--delays", "0",
           "2", "--episodes", "2", "--batch-size", "2", "--episode-length", "20", "--latency-chunks", "2",
           "--out", out]  # fmt: skip
    proc = run_script(cmd, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    r = json.loads((out / "inference_delay" / "quick.json").read_text())
    assert [(c["delay"], c["mode"]) for c in r["cells"]] == [(0, "sync"), (2, "naive"), (2, "rtc")]
    for c in r["cells"]:
        assert c["seeds"] == [100000, 100001] and len(c["successes"]) == 2 and 0 <= c["avg_max_reward"] <= 1
    assert r["latency"]["plain_ms_median"] > 0 and r["latency"]["rtc_ms_median"] > 0 and r["git"]["commit"]
    again = run_script(cmd, timeout=300)
    assert again.returncode == 0 and again.stderr.count("done, skipped") == 3, again.stderr[-2000:]
    assert "extended_by" not in json.loads((out / "inference_delay" / "quick.json").read_text())
    # A later command with another delay adds its cells and is recorded beside the first one.
    more = run_script([*cmd, "--delays", "0", "1", "2", "--modes", "naive", "--latency-chunks", "0"], timeout=600)
    assert more.returncode == 0, more.stderr[-4000:]
    r = json.loads((out / "inference_delay" / "quick.json").read_text())
    assert [(c["delay"], c["mode"]) for c in r["cells"]] == [(0, "sync"), (2, "naive"), (2, "rtc"), (1, "naive")]
    assert r["command"] == ["python", "benchmarks/inference_delay.py", *map(str, cmd[2:])]
    (added,) = r["extended_by"]
    assert added["cells"] == [[1, "naive"]] and added["command"][-3:] == ["naive", "--latency-chunks", "0"]
    # RTC by replacement: its own file, the method recorded in the settings (argparse: the last flag wins)
    replaced = [*cmd, "--name", "quick_replacement", "--delays", "2", "--modes", "rtc", "--rtc-inpainting",
                "replacement", "--latency-chunks", "0"]  # fmt: skip
    proc = run_script(replaced, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    r = json.loads((out / "inference_delay" / "quick_replacement.json").read_text())
    assert r["rtc"]["inpainting"] == "replacement" and [(c["delay"], c["mode"]) for c in r["cells"]] == [(2, "rtc")]
    assert report_inference_delay.rtc_setting(r) == "replacement, LINEAR weights"
