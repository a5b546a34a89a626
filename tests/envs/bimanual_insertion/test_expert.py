"""The scripted expert seats the adapter at every noise level."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import pytest

from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv

from .helpers import run_expert


@pytest.mark.parametrize(("seed", "noise"), [(0, "none"), (1, "none"), (2, "low"), (3, "high")])
def test_expert_seats_the_adapter(seed, noise):
    env = BimanualInsertionEnv(obs_type="state", noise=noise)
    info, rewards = run_expert(env, seed)
    assert info["is_success"], f"seed {seed} noise {noise}: {env.peg_errors()}"
    assert len(rewards) < 300
