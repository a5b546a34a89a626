"""benchmarks/time_to_success.py: the per-episode recorder, the summary and the demonstrations' motion."""

import math
import sys

import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
import gymnasium as gym
import numpy as np
import pytest
from benchmark_helpers import BENCH
from gymnasium.vector import AutoresetMode

from lerobot_tcfmp.benchmarking.episode_recorder import SeededEpisodeRecorder

sys.path.insert(0, str(BENCH))
import time_to_success as tts  # noqa: E402


def _vector(n: int, max_steps: int, recorders: list):
    def make_one():
        env = tts.SuccessTimeRecorder(
            gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos", max_episode_steps=max_steps)
        )
        recorders.append(env)
        return env

    return gym.vector.SyncVectorEnv([make_one] * n, autoreset_mode=AutoresetMode.SAME_STEP)


def test_recorder_measures_lead_and_speed_of_the_seeded_episode_only():
    recorders = []
    vec = _vector(2, 4, recorders)
    obs, _ = vec.reset(seed=[5, 6])
    start = obs["agent_pos"].astype(np.float64).copy()
    target = start + np.array([30.0, 0.0])
    for _ in range(7):  # 4 steps end the episodes (truncation), 3 more run on seedless autoreset episodes
        obs, *_ = vec.step(target.astype(np.float32))
    vec.close()
    for i, (recorder, seed) in enumerate(zip(recorders, (5, 6), strict=True)):
        assert list(recorder.episodes) == [seed]
        rec = recorder.episodes[seed]
        assert rec["steps"] == 4 and rec["done"] and rec["success_step"] is None
        assert set(rec["reward_steps"]) == {"0.5", "0.9"}
        # The first step's lead is exactly the commanded 30 px; the agent moves towards the target, never past it.
        assert rec["lead_sum"] >= 30.0 and 0.0 < rec["speed_sum"] <= 30.0 + 1e-6, (i, rec)


def test_recorder_counts_the_step_at_which_the_block_covers_the_goal():
    from lerobot_tcfmp.data.pusht_keypoints import set_env_to_state

    env = tts.SuccessTimeRecorder(gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos"))
    env.reset(seed=3)
    # agent far away, block exactly on gym-pusht's goal (256, 256, pi/4): success on the first step
    set_env_to_state(env, np.array([100.0, 100.0, 256.0, 256.0, math.pi / 4]))
    *_, terminated, _, info = env.step(np.array([100.0, 100.0]))
    env.close()
    assert terminated and info["is_success"] and env.episodes[3]["success_step"] == 1
    assert env.episodes[3]["reward_steps"] == {"0.5": 1, "0.9": 1}


def test_base_recorder_ignores_steps_after_the_episode_ends():
    class Count(SeededEpisodeRecorder):
        def record_step(self, rec, action, obs, reward, info):
            rec["recorded"] = rec.get("recorded", 0) + 1

    env = Count(gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos", max_episode_steps=2))
    obs, _ = env.reset(seed=1)
    for _ in range(4):
        obs, *_ = env.step(obs["agent_pos"])
    env.reset()  # seedless: not an evaluation episode
    env.step(obs["agent_pos"])
    env.close()
    assert list(env.episodes) == [1] and env.episodes[1]["recorded"] == 2 and env.episodes[1]["steps"] == 2


def test_summary_counts_time_outs_as_failures_within_each_limit():
    def ep(success, steps, lead, speed, half, ninety):
        return {
            "success_step": success,
            "steps": steps,
            "lead_sum": lead,
            "speed_sum": speed,
            "reward_steps": {"0.5": half, "0.9": ninety},
        }

    episodes = [
        ep(120, 120, 2400.0, 1200.0, 40, 100),
        ep(350, 350, 7000.0, 3500.0, 60, 110),
        ep(None, 600, 6000.0, 3000.0, 80, None),
        ep(250, 250, 5000.0, 2500.0, 50, 200),
    ]
    s = tts.summarise(episodes, episode_length=600)
    assert s["pc_success_within"] == {"200": 25.0, "300": 50.0, "400": 75.0, "600": 75.0}
    assert s["success_step_median"] == 250 and s["lead_mean"] == pytest.approx((20 + 20 + 10 + 20) / 4)
    assert s["speed_mean"] == pytest.approx((10 + 10 + 5 + 10) / 4)
    assert s["reward_milestones"] == {
        "0.5": {"pc_reached": 100.0, "step_median": 55.0},
        "0.9": {"pc_reached": 75.0, "step_median": 110},
    }


def test_demo_motion_of_a_converted_dataset(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    # two episodes: 3 frames moving 5 px per step along x, 2 frames still; actions lead the state by 10 px in y
    state = [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [50.0, 50.0], [50.0, 50.0]]
    action = [[x, y + 10.0] for x, y in state]
    (tmp_path / "data" / "chunk-000").mkdir(parents=True)
    table = pa.table(
        {"observation.state": state, "action": action, "episode_index": [0, 0, 0, 1, 1]},
    )
    pq.write_table(table, tmp_path / "data" / "chunk-000" / "file-000.parquet")
    m = tts.demo_motion(tmp_path)
    assert m["episodes"] == 2 and m["length_max"] == 3 and m["length_median"] == 2.5
    assert m["lead_mean"] == pytest.approx(10.0)
    assert m["speed_mean"] == pytest.approx((5 + 5 + 0) / 3)  # no step across the episode boundary


def test_override_values_parse_as_json_or_text():
    assert tts._parse_override("guidance_scale=1.0") == ("guidance_scale", 1.0)
    assert tts._parse_override("solver=euler") == ("solver", "euler")
    with pytest.raises(Exception, match="field=value"):
        tts._parse_override("guidance_scale")


def test_demo_milestones_come_in_order_on_the_shared_demonstrations():
    m = tts.demo_reward_milestones(max_episodes=3)
    assert set(m) == {"0.5", "0.9", "success"}
    reached = [m[k] for k in ("0.5", "0.9", "success")]
    assert [r["pc_reached"] for r in reached] == sorted((r["pc_reached"] for r in reached), reverse=True)
    assert reached[0]["pc_reached"] > 0 and reached[0]["step_median"] <= reached[1]["step_median"]
