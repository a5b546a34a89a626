"""The insertion env after an episode ends, on degenerate actions and on bad constructor arguments."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import gymnasium as gym
import numpy as np
import pytest

from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

IDENTITY = np.tile(np.r_[1.0, 0, 0, 1, 0, 0, 0, 0, 0], 2)


@pytest.fixture(scope="module")
def env():
    env = BimanualInsertionEnv(obs_type="state")
    yield env
    env.close()


def _run_expert_to_success(env, seed: int = 0) -> list[float]:
    expert = InsertionExpert()
    env.reset(seed=seed)
    rewards = []
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(expert.act(env))
        rewards.append(reward)
        if terminated:
            assert info["is_success"]
            return rewards
    raise AssertionError("the expert did not seat the adapter")


def test_success_bonus_is_paid_once_then_stepping_raises(env):
    rewards = _run_expert_to_success(env)
    assert sum(r > 50 for r in rewards) == 1
    with pytest.raises(RuntimeError, match=r"terminated at step \d+ \(success\); call reset\(\)"):
        env.step(IDENTITY)
    env.reset(seed=1)
    _, reward, terminated, _, _ = env.step(IDENTITY)  # a new episode steps normally
    assert not terminated and -2.0 <= reward <= 0.0


def test_stepping_after_a_physics_failure_raises(env):
    env.reset(seed=5)
    env.data.qvel[:] = 1e12
    *_, terminated, _, info = env.step(IDENTITY)
    assert terminated and "failure_reason" in info
    with pytest.raises(RuntimeError, match="physics failure"):
        env.step(IDENTITY)
    env.reset(seed=5)
    assert np.all(np.isfinite(env.step(IDENTITY)[0]["agent_pos"]))


def test_lerobot_vector_env_resets_a_finished_episode_in_the_same_step():
    """lerobot-eval's vector envs (AutoresetMode.SAME_STEP) never step a terminated episode."""
    vec = gym.vector.SyncVectorEnv(
        [lambda: gym.make("lerobot_tcfmp/BimanualInsertion-v0", obs_type="state", max_episode_steps=300)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    vec.reset(seed=0)
    inner, expert = vec.envs[0].unwrapped, InsertionExpert()
    for _ in range(300):
        *_, terminated, truncated, _ = vec.step(expert.act(inner)[None])
        if terminated[0]:
            break
    assert terminated[0]
    obs, reward, terminated, _, _ = vec.step(IDENTITY[None])  # the fresh episode's first step
    assert not terminated[0] and np.all(np.isfinite(obs["agent_pos"]))
    vec.close()


def test_all_zeros_and_degenerate_rotations_mean_no_rotation():
    """Every finite action in the Box action space is valid; a 6D part with no frame is dR = I."""
    a, b = BimanualInsertionEnv(obs_type="state"), BimanualInsertionEnv(obs_type="state")
    a.reset(seed=2)
    b.reset(seed=2)
    hold = np.r_[1.0, 0, 0, 1, 0, 0, 0, 0, 0]
    parallel = np.r_[0.5, 0.5, 0.2, 0.2, -0.1, -0.1, 0, 0, 0]  # both columns equal: no frame
    for action in (np.zeros(18), np.r_[parallel, np.zeros(9)], np.r_[1e-9 * np.ones(6), np.zeros(3), hold]):
        assert a.action_space.contains(action.astype(np.float32))
        obs_a, r_a, *_ = a.step(action)
        obs_b, r_b, *_ = b.step(IDENTITY)
        np.testing.assert_array_equal(obs_a["agent_pos"], obs_b["agent_pos"])
        assert r_a == r_b
    rng = np.random.default_rng(0)
    for _ in range(20):  # samples of the action space are accepted
        if a.step(rng.uniform(-1, 1, 18).astype(np.float32))[2]:
            break
    a.close()
    b.close()


@pytest.mark.parametrize(
    "kwargs,match",
    [({"max_delta_pos": float("nan")}, "max_delta_pos"), ({"max_delta_pos": 0.0}, "max_delta_pos"),
     ({"max_delta_rot": -0.1}, "max_delta_rot"), ({"max_delta_rot": float("inf")}, "max_delta_rot"),
     ({"observation_width": 0}, "observation_width"), ({"visualization_height": 2.5}, "visualization_height")],
)
def test_constructor_numbers_are_range_checked(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BimanualInsertionEnv(obs_type="state", **kwargs)
