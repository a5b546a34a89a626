"""The LeRobot EnvConfigs (`bimanual_insertion`, `pusht_goal`): features, gym kwargs, and the envs that
lerobot's `make_env` builds from them."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import pytest

from lerobot_tcfmp import compat
from lerobot_tcfmp.envs import PUSHT_GOAL_ID
from lerobot_tcfmp.envs.bimanual_insertion.prompts import P1
from lerobot_tcfmp.envs.configs import PushTGoalEnvConfig
from lerobot_tcfmp.envs.pusht_goal.goals import INSTRUCTIONS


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
    assert cfg.features_map["pixels/front"] == f"{OBS_IMAGES}.front" and cfg.features_map["agent_pos"] == OBS_STATE
    assert cfg.gym_kwargs["noise"] == "low" and cfg.gym_kwargs["max_episode_steps"] == 300
    vec = compat.only_env(make_env(cfg, n_envs=1))
    obs, _ = vec.reset(seed=0)
    batch = compat.policy_observation(vec, obs)  # what lerobot-eval gives the policy
    assert batch[OBS_STATE].shape == (1, 36) and batch[f"{OBS_IMAGES}.front"].shape == (1, 3, 96, 96)
    assert tuple(vec.call("task_description")) == (P1,)
    vec.close()


def test_env_config_reaches_the_env_through_lerobot_make_env():
    """`--env.type=pusht_goal --env.goal=lower_right`: lerobot builds our env; the instruction it passes to
    the policy (`task_description`) names the goal, or is the one given."""
    from lerobot.envs import close_envs, make_env
    from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

    cfg = PushTGoalEnvConfig(goal="lower_right", obs_type="environment_state_agent_pos")
    assert cfg.type == "pusht_goal" and cfg.gym_id == PUSHT_GOAL_ID
    assert set(cfg.features) == {"action", "agent_pos", "environment_state"}
    assert cfg.gym_kwargs["goal"] == "lower_right"  # the env's goal pose from it: tests/envs/pusht_goal
    envs = make_env(cfg, n_envs=2, use_async_envs=False)
    vec = compat.only_env(envs)
    try:
        obs, info = vec.reset(seed=[100000, 100001])
        assert list(vec.call("task_description")) == [INSTRUCTIONS["lower_right"]] * 2
        batch = compat.policy_observation(vec, obs)
        assert batch[OBS_ENV_STATE].shape == (2, 16) and batch[OBS_STATE].shape == (2, 2)
        assert vec.call("_max_episode_steps")[0] == 300
    finally:
        close_envs(envs)
    swapped = PushTGoalEnvConfig(goal="lower_right", instruction=INSTRUCTIONS["centre"])
    assert swapped.gym_kwargs["instruction"] == INSTRUCTIONS["centre"]
    assert PushTGoalEnvConfig(instruction="").task_description == ""
    assert PushTGoalEnvConfig().features["pixels"].shape == (96, 96, 3)
    with pytest.raises(ValueError, match="obs_type"):
        PushTGoalEnvConfig(obs_type="state")
