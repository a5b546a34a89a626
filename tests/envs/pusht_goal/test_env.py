"""Two-goal PushT env (`lerobot_tcfmp/PushTGoal-v0`) against gym-pusht itself and the moved-goal
demonstrations: the standard goal reproduces gym-pusht exactly, success, rendering and coverage at each goal."""

import math

import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
import gymnasium as gym
import numpy as np
import pytest

import lerobot_tcfmp  # noqa: F401  (registers lerobot_tcfmp/PushTGoal-v0 and pusht_goal)
from lerobot_tcfmp.data.pusht_keypoints import keypoints_from_block_pose, keypoints_from_state, set_env_to_state
from lerobot_tcfmp.data.pusht_source import MOVED_GOAL_ZARR_NAME, PushTZarr
from lerobot_tcfmp.envs import PUSHT_GOAL_ID
from lerobot_tcfmp.envs.pusht_goal.env import block_coverage
from lerobot_tcfmp.envs.pusht_goal.goals import GOAL_POSES, resolve_goal

LIGHT_GREEN = np.array([144, 238, 144])  # pygame's "LightGreen", gym-pusht's target colour


def _pair(obs_type: str):
    ours = gym.make(PUSHT_GOAL_ID, goal="centre", obs_type=obs_type)
    theirs = gym.make("gym_pusht/PushT-v0", obs_type=obs_type)
    return ours, theirs


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("obs_type", ["state", "environment_state_agent_pos", "pixels_agent_pos"])
def test_standard_goal_reproduces_gym_pusht_exactly(obs_type):
    """Same seed, same actions: identical observations, rewards, flags, infos and rendered frames."""
    ours, theirs = _pair(obs_type)
    obs_a, info_a = ours.reset(seed=7)
    obs_b, info_b = theirs.reset(seed=7)
    _assert_same(obs_a, obs_b)
    _assert_same(info_a, info_b)
    block = np.asarray(info_a["block_pose"])
    # Drive the agent through the block and beyond, so contacts and block motion are compared too.
    targets = np.linspace(info_a["pos_agent"], block[:2] + 2.0 * (block[:2] - info_a["pos_agent"]), 40)
    targets = np.clip(targets, 0, 512).astype(np.float32)
    for action in targets:
        out_a = ours.step(action)
        out_b = theirs.step(action)
        for x, y in zip(out_a, out_b, strict=True):
            _assert_same(x, y)
    assert not np.allclose(out_a[4]["block_pose"], block), "the block should have been pushed"
    np.testing.assert_array_equal(ours.render(), theirs.render())
    ours.close()
    theirs.close()


def _block_on(goal_env: str, pose) -> tuple[float, bool, bool, dict]:
    env = gym.make(PUSHT_GOAL_ID, goal=goal_env, obs_type="state")
    env.reset(seed=0)
    agent = np.array([40.0, 470.0])  # far from both goals
    set_env_to_state(env, np.array([*agent, *pose]))
    _, reward, terminated, _, info = env.step(agent.astype(np.float32))  # hold the agent still
    env.close()
    return reward, terminated, info["is_success"], info


def test_block_on_the_moved_goal_succeeds_only_in_the_moved_env():
    pose = GOAL_POSES["lower_right"]
    reward, terminated, success, info = _block_on("lower_right", pose)
    assert reward == 1.0 and terminated and success
    assert info["coverage"] == pytest.approx(1.0)
    np.testing.assert_array_equal(info["goal_pose"], pose)
    reward, terminated, success, info = _block_on("centre", pose)
    assert reward < 0.5 and not terminated and not success
    # and the other way round: gym-pusht's goal succeeds only in the standard env
    assert _block_on("centre", GOAL_POSES["centre"])[2] and not _block_on("lower_right", GOAL_POSES["centre"])[2]


def test_explicit_pose_goal():
    name, pose = resolve_goal((356, 356, math.pi / 4))
    assert name == "lower_right"
    np.testing.assert_array_equal(pose, GOAL_POSES["lower_right"])
    assert resolve_goal("[356, 356, 0.7853981633974483]")[0] == "lower_right"
    reward, terminated, success, _ = _block_on((300.0, 200.0, 1.0), (300.0, 200.0, 1.0))
    assert success and terminated
    env = gym.make(PUSHT_GOAL_ID, goal="300, 200, 1.0")
    assert env.unwrapped.goal_name is None
    assert env.unwrapped.task_description == "Push the T-shaped block onto the T-shaped target."


def _green_centroid(frame: np.ndarray) -> np.ndarray:
    """(x, y) in gym-pusht world units (512 x 512) of the target's light-green pixels."""
    ys, xs = np.nonzero(np.all(frame == LIGHT_GREEN, axis=-1))
    assert len(xs) > 100, "no target drawn"
    return np.array([xs.mean(), ys.mean()]) * 512 / frame.shape[1]


@pytest.mark.parametrize("goal", ["centre", "lower_right"])
def test_rendering_draws_the_target_at_the_goal(goal):
    env = gym.make(
        PUSHT_GOAL_ID, goal=goal, obs_type="pixels_agent_pos", visualization_width=512, visualization_height=512
    )
    env.reset(seed=0)
    set_env_to_state(env, np.array([40.0, 40.0, 100.0, 460.0, 0.0]))  # agent and block away from both goals
    frame = env.render()
    # Expected: the area centroid of the T placed at the goal pose with gym-pusht's block geometry.
    pose = GOAL_POSES[goal]
    corners = keypoints_from_block_pose(np.array(pose)).reshape(2, 4, 2)  # two rectangles
    areas = np.array([120.0 * 30.0, 30.0 * 90.0])
    expected = (corners.mean(axis=1) * areas[:, None]).sum(axis=0) / areas.sum()
    np.testing.assert_allclose(_green_centroid(frame), expected, atol=3.0)
    env.close()


def test_moved_goal_demonstrations_are_rendered_by_the_moved_env():
    """Stored moved-goal frames (target drawn at the lower right) equal our re-rendering in the
    lower-right env, not in the standard one; their keypoints equal our observation."""
    source = PushTZarr(name=MOVED_GOAL_ZARR_NAME)
    envs = {g: gym.make(PUSHT_GOAL_ID, goal=g, obs_type="pixels_agent_pos") for g in ("centre", "lower_right")}
    for env in envs.values():
        env.reset(seed=0)
    for index in (0, 1000, 24643):
        state = source.state[index]
        stored = source.read_images(index, index + 1)[0].astype(np.float64)
        diff = {}
        for goal, env in envs.items():
            set_env_to_state(env, state)
            diff[goal] = np.abs(env.unwrapped._render().astype(np.float64) - stored).mean()
        assert diff["lower_right"] < 0.5 and diff["centre"] > 1.5, diff  # (mean abs over all pixels, of 255)
        observed = envs["lower_right"].unwrapped.get_keypoints(envs["lower_right"].unwrapped._block_shapes)
        np.testing.assert_allclose(keypoints_from_state(state), observed.reshape(16), atol=1e-4)
    # The demonstrations end near the moved goal (README: coverage about 0.94), far from the centre.
    last = source.state[source.episode_ends[:20] - 1]
    cover = {g: np.mean([block_coverage(s[2:], GOAL_POSES[g]) for s in last]) for g in GOAL_POSES}
    assert cover["lower_right"] > 0.8 and cover["centre"] < 0.2, cover


def test_block_coverage_equals_the_env_coverage():
    """`block_coverage` is gym-pusht's own coverage rule, for any goal pose (the benchmark scores both goals)."""
    env = gym.make(PUSHT_GOAL_ID, goal="lower_right", obs_type="state")
    env.reset(seed=3)
    set_env_to_state(env, np.array([300.0, 440.0, 372.0, 350.0, math.pi / 4 + 0.3]))  # block near the goal
    seen = []
    for target in np.linspace([300.0, 440.0], [390.0, 330.0], 25, dtype=np.float32):  # push it around
        _, _, _, _, info = env.step(target)
        seen.append(info["coverage"])
        assert block_coverage(info["block_pose"], GOAL_POSES["lower_right"]) == pytest.approx(info["coverage"])
        assert block_coverage(info["block_pose"], GOAL_POSES["centre"]) < 0.05
    assert len(set(np.round(seen, 4))) > 5 and 0.2 < max(seen) < 1.0, seen  # the block moved over the goal
    env.close()
