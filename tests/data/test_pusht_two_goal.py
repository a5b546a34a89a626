"""The two-goal PushT dataset (`tcfmp-convert-pusht --two-goal`), checked against both shared zarr stores
and the two-goal env's own observations."""

import gymnasium as gym
import numpy as np
import pytest

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_tcfmp.data.pusht_keypoints import set_env_to_state
from lerobot_tcfmp.data.pusht_source import MOVED_GOAL_ZARR_NAME, PushTZarr
from lerobot_tcfmp.data.pusht_two_goal import TWO_GOAL_REPO_ID, check_two_goal, convert_two_goal_pusht
from lerobot_tcfmp.envs import PUSHT_GOAL_ID
from lerobot_tcfmp.envs.pusht_goal.goals import INSTRUCTIONS
from lerobot_tcfmp.scripts.convert_pusht import main

N = 2  # episodes per goal


@pytest.fixture(scope="module")
def sources():
    return {"centre": PushTZarr(), "lower_right": PushTZarr(name=MOVED_GOAL_ZARR_NAME)}


@pytest.fixture(scope="module")
def merged(tmp_path_factory):
    root = tmp_path_factory.mktemp("two_goal") / "ds"
    convert_two_goal_pusht(root, num_episodes=N, images=False, environment_state=True, progress=False)
    return LeRobotDataset(TWO_GOAL_REPO_ID, root=root)


def _column(dataset, key):
    return np.stack([np.asarray(v) for v in dataset.hf_dataset[key]])


def test_episodes_of_both_sets_in_order_with_their_goal_instruction(merged, sources):
    lengths = [*sources["centre"].episode_lengths[:N], *sources["lower_right"].episode_lengths[:N]]
    assert merged.meta.total_episodes == 2 * N and merged.meta.total_frames == sum(lengths)
    assert list(merged.meta.episodes["length"]) == lengths
    expected = [INSTRUCTIONS["centre"]] * N + [INSTRUCTIONS["lower_right"]] * N
    assert [list(t) for t in merged.meta.episodes["tasks"]] == [[t] for t in expected]
    assert set(merged.meta.tasks.index) == set(INSTRUCTIONS.values())
    starts = np.cumsum([0, *lengths[:-1]])
    for episode, (start, task) in enumerate(zip(starts, expected, strict=True)):
        frame = merged[int(start)]
        assert frame["task"] == task and int(frame["episode_index"]) == episode
    assert merged[len(merged) - 1]["task"] == INSTRUCTIONS["lower_right"]


def test_values_equal_both_sources(merged, sources):
    state = np.concatenate([s.state[: s.episode_ends[N - 1]] for s in sources.values()])
    action = np.concatenate([s.action[: s.episode_ends[N - 1]] for s in sources.values()])
    np.testing.assert_array_equal(_column(merged, OBS_STATE), state[:, :2])
    np.testing.assert_array_equal(_column(merged, ACTION), action)
    # Normalisation statistics cover both goals' frames (the lower-right set pushes further right/down).
    np.testing.assert_allclose(merged.meta.stats[ACTION]["max"], action.max(axis=0), rtol=1e-6)
    np.testing.assert_allclose(merged.meta.stats[ACTION]["min"], action.min(axis=0), rtol=1e-6)


def test_moved_goal_keypoints_are_the_two_goal_env_observation(merged, sources):
    """observation.environment_state of the lower-right episodes = what PushTGoal-v0 (goal lower_right)
    observes in the stored state: the same gym-pusht geometry."""
    moved = sources["lower_right"]
    offset = int(sources["centre"].episode_ends[N - 1])
    env_state = _column(merged, OBS_ENV_STATE)
    env = gym.make(PUSHT_GOAL_ID, goal="lower_right", obs_type="environment_state_agent_pos")
    env.reset(seed=0)
    for index in (0, 50, int(moved.episode_ends[N - 1]) - 1):
        set_env_to_state(env, moved.state[index])
        observed = env.unwrapped.get_obs()["environment_state"]
        np.testing.assert_allclose(env_state[offset + index], observed, atol=1e-4)
    env.close()


def test_images_of_both_sets(tmp_path, sources):
    root = tmp_path / "ds"
    convert_two_goal_pusht(root, num_episodes=1, images=True, progress=False)
    dataset = LeRobotDataset(TWO_GOAL_REPO_ID, root=root)
    first_moved = int(sources["centre"].episode_ends[0])
    for index, (source, source_index) in {
        0: (sources["centre"], 0),
        len(dataset) - 1: (sources["lower_right"], len(dataset) - 1 - first_moved),
    }.items():
        pixels = np.rint(dataset[index][OBS_IMAGE].permute(1, 2, 0).numpy() * 255).astype(np.uint8)
        np.testing.assert_array_equal(pixels, source.read_images(source_index, source_index + 1)[0])


def test_cli_two_goal_and_verify(tmp_path):
    root = tmp_path / "ds"
    flags = ["--root", str(root), "--two-goal", "--episodes", "1", "--no-images", "--environment-state"]
    assert main([*flags, "--no-progress"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]  # no scratch parts, no .partial left
    assert main([*flags, "--verify"]) == 0
    assert check_two_goal(root, num_episodes=1, images=False, environment_state=True) == []
    assert main([*flags[:4], "2", *flags[5:], "--verify"]) == 1  # another conversion
    problems = check_two_goal(root, num_episodes=1, images=False, environment_state=False)
    assert problems and "features" in problems[0]


def test_cli_goal_converts_that_goals_set_with_its_instruction(tmp_path, sources):
    root = tmp_path / "ds"
    assert main(["--root", str(root), "--goal", "lower_right", "--episodes", "1", "--no-images", "--no-progress"]) == 0
    dataset = LeRobotDataset("local/pusht", root=root)
    assert len(dataset) == sources["lower_right"].episode_ends[0]
    np.testing.assert_array_equal(_column(dataset, ACTION), sources["lower_right"].action[: len(dataset)])
    assert dataset[0]["task"] == INSTRUCTIONS["lower_right"]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--two-goal", "--zarr", "x.zarr"], "drop --zarr"),
        (["--two-goal", "--instruction", "go"], "drop --instruction"),
        (["--two-goal", "--episodes", "152"], "[1, 151] for the lower_right set"),
    ],
)
def test_cli_two_goal_bad_flags_are_clear_errors(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        main(["--root", str(tmp_path / "ds"), "--no-images", *argv])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_error_while_merging_leaves_nothing(tmp_path, monkeypatch):
    import lerobot.datasets.dataset_tools as dataset_tools

    def boom(*args, **kwargs):
        kwargs["output_dir"].mkdir()  # half-written
        raise RuntimeError("merge failed")

    monkeypatch.setattr(dataset_tools, "merge_datasets", boom)
    with pytest.raises(RuntimeError, match="merge failed"):
        convert_two_goal_pusht(tmp_path / "ds", num_episodes=1, images=False, progress=False)
    assert list(tmp_path.iterdir()) == []  # neither the root, its .partial nor the scratch parts
