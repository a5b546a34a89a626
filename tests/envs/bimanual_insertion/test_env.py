"""BimanualInsertionEnv: seeded determinism, noise, malformed actions, physics failures, the gym API with
cameras, the state layout, the environment-state copy, and the env after an episode ends, on degenerate
actions and on bad constructor arguments."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import gymnasium as gym
import numpy as np
import pytest

from lerobot_tcfmp import compat
from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert
from lerobot_tcfmp.envs.bimanual_insertion.noise import NOISE_LEVELS, NoiseSpec, split_noise
from lerobot_tcfmp.envs.bimanual_insertion.prompts import P3
from lerobot_tcfmp.envs.bimanual_insertion.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_sixd,
    sixd_to_matrix,
)

IDENTITY = np.tile(np.r_[1.0, 0, 0, 1, 0, 0, 0, 0, 0], 2)  # hold still: dR = I, dp = 0


def _trajectory(env, seed, n=15):
    expert = InsertionExpert()
    obs, _ = env.reset(seed=seed)
    out = [obs["agent_pos"]]
    for _ in range(n):
        obs, r, *_ = env.step(expert.act(env))
        out.append(np.append(obs["agent_pos"], r))
    return out


def test_seeded_determinism():
    a, b = (
        BimanualInsertionEnv(obs_type="state", noise="low"),
        BimanualInsertionEnv(obs_type="state", noise="low"),
    )
    ta, tb = _trajectory(a, 7), _trajectory(b, 7)
    for x, y in zip(ta, tb, strict=True):
        np.testing.assert_array_equal(x, y)
    tc = _trajectory(b, 8)
    assert not np.array_equal(ta[0], tc[0])


def test_noise_off_is_bit_identical():
    plain = BimanualInsertionEnv(obs_type="state")
    off = BimanualInsertionEnv(obs_type="state", noise="none")
    zero = BimanualInsertionEnv(obs_type="state", noise=NoiseSpec())
    low = BimanualInsertionEnv(obs_type="state", noise="low")
    t_plain, t_off, t_zero, t_low = (_trajectory(e, 11) for e in (plain, off, zero, low))
    for x, y, z in zip(t_plain, t_off, t_zero, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)
    assert not np.array_equal(t_plain[-1], t_low[-1])


def test_noise_free_state_is_the_observation_without_its_noise_and_draws_nothing():
    clean_env = BimanualInsertionEnv(obs_type="state")
    obs, _ = clean_env.reset(seed=5)
    np.testing.assert_array_equal(clean_env.noise_free_state(), obs["agent_pos"])  # no noise: the same numbers
    probed, plain = (BimanualInsertionEnv(obs_type="state", noise="low") for _ in range(2))
    expert = InsertionExpert()
    obs_p, _ = probed.reset(seed=5)
    obs_q, _ = plain.reset(seed=5)
    gaps = []
    for _ in range(10):
        clean = probed.noise_free_state()
        gaps.append(np.abs(clean - obs_p["agent_pos"]).max())
        # The state behind the noisy observation: the peg-hole part before the cube root equals the env's own.
        np.testing.assert_allclose(clean[9:12] ** 3, probed.peg_errors()[0], rtol=1e-5, atol=1e-6)
        action = expert.act(probed)
        obs_p, *_ = probed.step(action)
        obs_q, *_ = plain.step(action)
        np.testing.assert_array_equal(obs_p["agent_pos"], obs_q["agent_pos"])  # the noise sequence is untouched
    assert min(gaps) > 0  # the observation is noisy, the noise-free state is not


def test_clip_action_keeps_what_the_robot_executes():
    env = BimanualInsertionEnv(obs_type="state")
    env.reset(seed=2)
    small = IDENTITY.copy()
    small[6:9] = [0.01, -0.005, 0.002]
    np.testing.assert_array_equal(env.clip_action(small), small.astype(np.float32))  # within limits: untouched
    big = IDENTITY.copy()
    big[6:9] = [0.2, 0.1, 0.0]  # 22 cm: scaled to 3 cm, same direction
    rot = axis_angle_to_matrix(np.array([0.0, 0.0, 0.6]))  # 0.6 rad about z: limited to 0.2 rad
    big[9:15] = matrix_to_sixd(rot)
    out = env.clip_action(big)
    assert out.dtype == np.float32 and np.isclose(np.linalg.norm(out[6:9]), 0.03, rtol=1e-6)
    np.testing.assert_allclose(out[6:9] / np.linalg.norm(out[6:9]), big[6:9] / np.linalg.norm(big[6:9]), rtol=1e-6)
    np.testing.assert_allclose(matrix_to_axis_angle(sixd_to_matrix(out[9:15])), [0, 0, 0.2], atol=1e-6)
    np.testing.assert_array_equal(out[:6], big[:6].astype(np.float32))  # the other parts keep their numbers
    np.testing.assert_array_equal(out[15:], big[15:].astype(np.float32))
    # Without noise, stepping the clipped action moves the robot as stepping the raw one (step limits it too).
    twin = BimanualInsertionEnv(obs_type="state")
    twin.reset(seed=2)
    a, b = env.step(out)[0]["agent_pos"], twin.step(big)[0]["agent_pos"]
    np.testing.assert_allclose(a, b, atol=1e-5)
    with pytest.raises(ValueError, match="shape"):
        env.clip_action(np.zeros(17))
    with pytest.raises(ValueError, match="complex128"):  # before the float32 copy would drop the imaginary part
        env.clip_action(IDENTITY + 1j)


def test_split_noise_separates_the_action_and_the_observation_halves():
    action_only, obs_only = split_noise(NOISE_LEVELS["low"])
    assert action_only.action_bias == NOISE_LEVELS["low"].action_bias and action_only.obs_bias == 0
    assert obs_only.obs_bias == NOISE_LEVELS["low"].obs_bias and obs_only.ft_bias == NOISE_LEVELS["low"].ft_bias
    assert obs_only.action_scale == obs_only.action_bias == obs_only.action_rot_deg == 0
    envs = {k: BimanualInsertionEnv(obs_type="state", noise=v) for k, v in
            (("none", "none"), ("action", action_only), ("obs", obs_only))}  # fmt: skip
    for env in envs.values():
        env.reset(seed=3)
    expert = {k: InsertionExpert() for k in envs}
    for _ in range(8):
        obs = {k: env.step(expert[k].act(env))[0]["agent_pos"] for k, env in envs.items()}
        # Action noise alone: the observation is exact; observation noise alone: the physics is untouched.
        np.testing.assert_array_equal(obs["action"], envs["action"].noise_free_state())
        np.testing.assert_array_equal(envs["obs"].peg_errors(), envs["none"].peg_errors())
        assert not np.array_equal(obs["obs"], obs["none"])
    assert not np.allclose(envs["action"].peg_errors(), envs["none"].peg_errors())


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(17), "shape"),
        (np.zeros((2, 9)), "shape"),
        (np.r_[np.nan, np.zeros(17)], "non-finite"),
        (np.r_[np.zeros(10), np.inf, np.zeros(7)], "non-finite"),
        (["a"] * 18, "numeric"),
        (np.zeros(18, dtype=complex), r"numeric and real .*got dtype complex128 \(numpy would drop the imaginary"),
        (np.r_[1.0, np.zeros(17)] + 1e-3j, "complex128"),
        (np.zeros(18, dtype=bool), "got dtype bool"),
        (["1.0"] * 18, "numeric and real"),  # numpy would parse the strings
        (np.array([0.0] * 17 + [None]), "got dtype object"),
    ],
)
def test_malformed_action_raises_and_leaves_state(state_env, action, match):
    state_env.reset(seed=4)
    qpos = state_env.data.qpos.copy()
    mocap = state_env.data.mocap_pos.copy()
    with pytest.raises(ValueError, match=match):
        state_env.step(action)
    np.testing.assert_array_equal(state_env.data.qpos, qpos)
    np.testing.assert_array_equal(state_env.data.mocap_pos, mocap)
    identity = np.tile(np.r_[1.0, 0, 0, 1, 0, 0, 0, 0, 0], 2)
    _, _, terminated, _, info = state_env.step(identity)
    assert not terminated and np.all(np.isfinite(state_env.data.qpos))


def test_physics_blow_up_ends_episode_as_failure(state_env):
    state_env.reset(seed=5)
    state_env.data.qvel[:] = 1e12
    identity = np.tile(np.r_[1.0, 0, 0, 1, 0, 0, 0, 0, 0], 2)
    obs, reward, terminated, truncated, info = state_env.step(identity)
    assert terminated and not info["is_success"]
    assert "failure_reason" in info
    assert np.all(np.isfinite(obs["agent_pos"]))


def test_gym_make_observation_and_render():
    env = gym.make(
        "lerobot_tcfmp/BimanualInsertion-v0",
        instruction="P3",
        observation_width=64,
        observation_height=48,
        max_episode_steps=5,
    )
    obs, info = env.reset(seed=0)
    assert info == {"is_success": False}
    assert obs["agent_pos"].shape == (36,) and obs["agent_pos"].dtype == np.float32
    assert set(obs["pixels"]) == {"front", "left_wrist", "right_wrist"}
    for img in obs["pixels"].values():
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 5
    assert env.observation_space.contains(obs)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (240, 320, 3)
    assert env.unwrapped.task_description == P3 and env.unwrapped.task == "BimanualInsertion-v0"
    assert env.metadata["render_fps"] == 50
    identity = np.tile(np.r_[1.0, 0, 0, 1, 0, 0, 0, 0, 0], 2).astype(np.float32)
    for _ in range(5):
        obs, r, terminated, truncated, info = env.step(identity)
        assert "is_success" in info
    assert truncated
    env.close()


def test_state_layout_at_hover(state_env):
    state_env.reset(seed=6)
    obs = state_env._state()
    assert obs.shape == (36,)
    # At reset the adapter is 0.5-0.7 m from the hover pose: p_hover - p_ee is large, and
    # (R_hover R_ee^T) is a 10-40 degree yaw.
    for k in range(2):
        arm = obs[18 * k : 18 * (k + 1)]
        assert 0.45 < np.linalg.norm(arm[6:9]) < 0.8
        yaw = np.degrees(np.arccos(np.clip(sixd_to_matrix(arm[:6])[0, 0], -1, 1)))
        assert 8 < yaw < 42
        np.testing.assert_allclose(arm[9:12] ** 3, state_env.peg_errors()[k], atol=1e-6)


def test_environment_state_obs_type_copies_the_state():
    """`environment_state_agent_pos` (for LeRobot's diffusion policy) adds a copy of the state and draws
    no extra random numbers: the trajectory equals the `state` env's, and LeRobot maps the copy to
    observation.environment_state."""
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

    plain = BimanualInsertionEnv(obs_type="state", noise="low")
    copied = BimanualInsertionEnv(obs_type="environment_state_agent_pos", noise="low")
    assert set(copied.observation_space.spaces) == {"agent_pos", "environment_state"}
    for x, y in zip(_trajectory(plain, 3, n=5), _trajectory(copied, 3, n=5), strict=True):
        np.testing.assert_array_equal(x, y)
    obs, _ = copied.reset(seed=3)
    np.testing.assert_array_equal(obs["environment_state"], obs["agent_pos"])
    assert obs["environment_state"] is not obs["agent_pos"]  # a copy, not an alias

    cfg = make_env_config("bimanual_insertion", noise="low", obs_type="environment_state_agent_pos")
    assert cfg.features["environment_state"].shape == (36,) and cfg.features_map["environment_state"] == OBS_ENV_STATE
    assert cfg.gym_kwargs["cameras"] == ()
    vec = compat.only_env(make_env(cfg, n_envs=1))
    batch = compat.policy_observation(vec, vec.reset(seed=0)[0])
    vec.close()
    assert batch[OBS_STATE].shape == (1, 36) and batch[OBS_ENV_STATE].shape == (1, 36)
    assert batch[OBS_STATE].equal(batch[OBS_ENV_STATE])


# ---- after the episode ends, degenerate actions, constructor checks --------------------------------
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


def test_success_bonus_is_paid_once_then_stepping_raises(state_env):
    rewards = _run_expert_to_success(state_env)
    assert sum(r > 50 for r in rewards) == 1
    with pytest.raises(RuntimeError, match=r"terminated at step \d+ \(success\); call reset\(\)"):
        state_env.step(IDENTITY)
    state_env.reset(seed=1)
    _, reward, terminated, _, _ = state_env.step(IDENTITY)  # a new episode steps normally
    assert not terminated and -2.0 <= reward <= 0.0


def test_stepping_after_a_physics_failure_raises(state_env):
    state_env.reset(seed=5)
    state_env.data.qvel[:] = 1e12
    *_, terminated, _, info = state_env.step(IDENTITY)
    assert terminated and "failure_reason" in info
    with pytest.raises(RuntimeError, match="physics failure"):
        state_env.step(IDENTITY)
    state_env.reset(seed=5)
    assert np.all(np.isfinite(state_env.step(IDENTITY)[0]["agent_pos"]))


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
    [
        ({"max_delta_pos": float("nan")}, "max_delta_pos"),
        ({"max_delta_pos": 0.0}, "max_delta_pos"),
        ({"max_delta_rot": -0.1}, "max_delta_rot"),
        ({"max_delta_rot": float("inf")}, "max_delta_rot"),
        ({"observation_width": 0}, "observation_width"),
        ({"visualization_height": 2.5}, "visualization_height"),
    ],
)
def test_constructor_numbers_are_range_checked(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BimanualInsertionEnv(obs_type="state", **kwargs)


def test_noise_free_copy_plans_without_touching_the_env():
    """Stepping the copy changes neither the env's simulation nor its noise stream, and the copy draws no noise:
    two copies stepped with the same actions stay identical."""
    envs = [BimanualInsertionEnv(obs_type="state", noise="low") for _ in range(2)]
    expert = InsertionExpert()
    for env in envs:
        env.reset(seed=5)
    for _ in range(3):
        a = envs[0].clip_action(expert.act(envs[0]))
        for env in envs:
            env.step(a)
    sims = [envs[0].noise_free_copy() for _ in range(2)]
    for _ in range(4):
        a = sims[0].clip_action(expert.act(sims[0]))
        outs = [sim.step(a)[0]["agent_pos"] for sim in sims]
        np.testing.assert_array_equal(outs[0], outs[1])
    np.testing.assert_array_equal(sims[0].noise_free_state(), sims[0]._state())  # no observation noise
    assert sims[0].step_index == envs[0].step_index + 4
    a = envs[0].clip_action(expert.act(envs[0]))
    np.testing.assert_array_equal(envs[0].step(a)[0]["agent_pos"], envs[1].step(a)[0]["agent_pos"])
