"""Tests of the bimanual insertion env, its expert, its LeRobot EnvConfig and the demo generator."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import gymnasium as gym
import mujoco
import numpy as np
import pytest
from lerobot_tcfmp.envs.bimanual_insertion import geometry as g
from lerobot_tcfmp.envs.bimanual_insertion import task as T
from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert
from lerobot_tcfmp.envs.bimanual_insertion.noise import NoiseSpec
from lerobot_tcfmp.envs.bimanual_insertion.prompts import P1, P3
from lerobot_tcfmp.envs.bimanual_insertion.rotations import (
    axis_angle_to_matrix,
    matrix_to_quat,
    matrix_to_sixd,
    quat_to_matrix,
    rot_z,
    sixd_to_matrix,
)


def random_rotation(rng):
    q = rng.normal(size=4)
    return quat_to_matrix(q / np.linalg.norm(q))


def run_expert(env, seed, max_steps=300):
    expert = InsertionExpert()
    env.reset(seed=seed)
    rewards, info = [], {}
    for _ in range(max_steps):
        _, r, terminated, truncated, info = env.step(expert.act(env))
        rewards.append(r)
        if terminated or truncated:
            break
    return info, rewards


@pytest.fixture(scope="module")
def state_env():
    env = BimanualInsertionEnv(obs_type="state")
    yield env
    env.close()


# ---------------------------------------------------------------- rotations
def test_sixd_layout_and_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(50):
        rot = random_rotation(rng)
        six = matrix_to_sixd(rot)
        np.testing.assert_array_equal(six, [rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1], rot[2, 0], rot[2, 1]])
        np.testing.assert_allclose(sixd_to_matrix(six), rot, atol=1e-12)


def test_gram_schmidt_on_noisy_input():
    rng = np.random.default_rng(1)
    for _ in range(50):
        rot = random_rotation(rng)
        noisy = matrix_to_sixd(rot) * rng.uniform(0.5, 2.0) + rng.normal(scale=0.05, size=6)
        out = sixd_to_matrix(noisy)
        np.testing.assert_allclose(out.T @ out, np.eye(3), atol=1e-12)
        assert np.linalg.det(out) == pytest.approx(1.0, abs=1e-12)
        a1 = noisy.reshape(3, 2)[:, 0]
        a2 = noisy.reshape(3, 2)[:, 1]
        np.testing.assert_allclose(out[:, 0], a1 / np.linalg.norm(a1), atol=1e-12)  # first column kept
        assert abs(out[:, 1] @ np.cross(a1, a2)) < 1e-9 and out[:, 1] @ a2 > 0  # second in span(a1, a2)
        assert np.linalg.norm(out - rot) < 0.5
    with pytest.raises(ValueError, match="parallel"):
        sixd_to_matrix(np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.0]))


def test_quaternion_and_axis_angle_agree():
    rng = np.random.default_rng(2)
    for _ in range(20):
        rot = random_rotation(rng)
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(rot)), rot, atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix(np.array([0, 0, 0.3])), rot_z(0.3), atol=1e-12)


# ---------------------------------------------------------------- geometry
def test_peg_layout_and_clearance(state_env):
    np.testing.assert_array_equal(
        g.PEG_XY, [[0.0925, 0.13], [-0.0925, 0.33], [-0.0925, -0.33], [0.0925, -0.13]]
    )
    m = state_env.model
    for k, (x, y) in enumerate(g.PEG_XY):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"peg_{k}")
        assert m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_CAPSULE
        assert m.geom_size[gid][0] == pytest.approx(0.005)
        np.testing.assert_allclose(m.geom_pos[gid][:2], [x, y], atol=1e-9)
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"peg_{k}")
        assert m.site_pos[site][2] == pytest.approx(g.STAND_TOP_Z)
    # Inscribed radius of each 16-box hole ring, read off the compiled model.
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "dynamic_adapter")
    geoms = [i for i in range(m.ngeom) if m.geom_bodyid[i] == body]
    for x, y in g.PEG_XY:
        inner = []
        for i in geoms:
            d = np.linalg.norm(m.geom_pos[i][:2] - [x, y])
            if d < 0.011 and m.geom_size[i][0] == pytest.approx(g.HOLE_RING_WIDTH / 2):
                inner.append(d - m.geom_size[i][0])
        assert len(inner) == 16
        np.testing.assert_allclose(inner, 0.0055, atol=1e-8)
    assert g.HOLE_RADIUS - g.PEG_RADIUS == pytest.approx(0.0005)


def test_only_one_orientation_fits():
    assert g.orientation_fits(np.eye(3))
    for deg in range(1, 360):
        assert not g.orientation_fits(rot_z(np.deg2rad(deg))), deg
    assert not g.orientation_fits(np.diag([-1.0, 1.0, 1.0]))  # turned over about y
    # Turned over about x (handles down) is the layout's only symmetry.
    assert g.orientation_fits(np.diag([1.0, -1.0, 1.0]))


def _drop_adapter(env, rot):
    env.reset(seed=0)
    for arm in env.arms:  # grippers out of the way
        env.robot.place(arm, np.array([1.5, 1.0 if arm == "left" else -1.0, 0.5]), np.eye(3))
    pos, _ = g.seated_adapter_pose()
    env.set_adapter_pose(pos + [0, 0, 0.03], rot)
    mujoco.mj_step(env.model, env.data, nstep=500)
    return env.adapter_pose()


def test_wrong_orientation_cannot_seat(state_env):
    pos, _ = _drop_adapter(state_env, np.eye(3))
    assert state_env.is_success(), state_env.peg_errors()
    for yaw in (np.pi, np.pi / 2, np.deg2rad(3.0)):
        pos, _ = _drop_adapter(state_env, rot_z(yaw))
        assert not state_env.is_success(), yaw
        assert np.max(np.linalg.norm(state_env.peg_errors()[:, :2], axis=1)) > 0.005


# ---------------------------------------------------------------- success and reward
def test_success_check_seated_and_unseated(state_env):
    assert T.is_seated(np.zeros((2, 3)))
    assert not T.is_seated(np.array([[0.0025, 0, 0], [0, 0, 0]]))
    assert not T.is_seated(np.array([[0, 0, 0], [0, 0, -0.001]]))
    state_env.reset(seed=3)
    pos, rot = g.seated_adapter_pose()
    state_env.set_adapter_pose(pos, rot)
    assert state_env.is_success()
    state_env.set_adapter_pose(pos + [0, 0, 0.005], rot)
    assert not state_env.is_success()
    state_env.set_adapter_pose(pos + [0.003, 0, 0], rot)
    assert not state_env.is_success()


def test_reward_bounds_and_success_bonus(state_env):
    assert T.tracking_reward(np.zeros((2, 3)), np.zeros((2, 3))) == 0.0
    big = T.tracking_reward(np.full((2, 3), 10.0), np.ones((2, 3)))
    assert -2.0 <= big < -1.5
    info, rewards = run_expert(state_env, seed=0)
    assert info["is_success"]
    assert all(-2.0 <= r <= 0.0 for r in rewards[:-1])
    assert 98.0 <= rewards[-1] <= 100.0


# ---------------------------------------------------------------- determinism, noise, actions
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


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(17), "shape"),
        (np.zeros((2, 9)), "shape"),
        (np.r_[np.nan, np.zeros(17)], "non-finite"),
        (np.r_[np.zeros(10), np.inf, np.zeros(7)], "non-finite"),
        (["a"] * 18, "numeric"),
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


# ---------------------------------------------------------------- expert
@pytest.mark.parametrize(("seed", "noise"), [(0, "none"), (1, "none"), (2, "low"), (3, "high")])
def test_expert_seats_the_adapter(seed, noise):
    env = BimanualInsertionEnv(obs_type="state", noise=noise)
    info, rewards = run_expert(env, seed)
    assert info["is_success"], f"seed {seed} noise {noise}: {env.peg_errors()}"
    assert len(rewards) < 300


# ---------------------------------------------------------------- gym API, cameras, LeRobot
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


def test_lerobot_env_config_and_make_env():
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

    assert EnvConfig.get_choice_class("bimanual_insertion").__name__ == "BimanualInsertionEnvConfig"
    with pytest.raises(ValueError, match="noise"):
        make_env_config("bimanual_insertion", noise="medium")
    cfg = make_env_config("bimanual_insertion", noise="low", cameras=["front"], instruction="P1")
    assert cfg.gym_id == "lerobot_tcfmp/BimanualInsertion-v0"
    assert cfg.features[ACTION].shape == (18,) and cfg.features["agent_pos"].shape == (36,)
    assert (
        cfg.features_map["pixels/front"] == f"{OBS_IMAGES}.front"
        and cfg.features_map["agent_pos"] == OBS_STATE
    )
    assert cfg.gym_kwargs["noise"] == "low" and cfg.gym_kwargs["max_episode_steps"] == 300
    vec = make_env(cfg, n_envs=1)["bimanual_insertion"][0]
    obs, _ = vec.reset(seed=0)
    assert obs["agent_pos"].shape == (1, 36) and obs["pixels"]["front"].shape == (1, 96, 96, 3)
    assert vec.call("task_description") == (P1,)
    vec.close()


def test_environment_state_obs_type_copies_the_state():
    """`environment_state_agent_pos` (for LeRobot's diffusion policy) adds a copy of the state and draws
    no extra random numbers: the trajectory equals the `state` env's, and LeRobot maps the copy to
    observation.environment_state."""
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.envs.utils import preprocess_observation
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
    vec = make_env(cfg, n_envs=1)["bimanual_insertion"][0]
    batch = preprocess_observation(vec.reset(seed=0)[0])
    vec.close()
    assert batch[OBS_STATE].shape == (1, 36) and batch[OBS_ENV_STATE].shape == (1, 36)
    assert batch[OBS_STATE].equal(batch[OBS_ENV_STATE])


def test_generated_dataset_loads(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_tcfmp.data.insertion_demos import main

    root = tmp_path / "demos"
    main(
        [
            "--root",
            str(root),
            "--repo-id",
            "local/test_insertion",
            "--episodes",
            "3",
            "--noise",
            "low",
            "--images",
            "--cameras",
            "front",
            "--image-size",
            "32",
            "--instruction",
            "P3",
            "--no-progress",
        ]
    )
    ds = LeRobotDataset("local/test_insertion", root=root)
    assert ds.num_episodes == 3
    item = ds[0]
    assert item["observation.state"].shape == (36,)
    assert item["action"].shape == (18,)
    assert item["observation.images.front"].shape == (3, 32, 32)
    assert item["task"] == P3


def test_package_import_does_not_load_mujoco():
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym, lerobot_tcfmp.envs; "
        "assert 'mujoco' not in sys.modules, 'mujoco imported'; "
        "assert 'lerobot_tcfmp/BimanualInsertion-v0' in gym.registry"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ, HF_HUB_OFFLINE="1"))
