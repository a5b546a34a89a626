"""Expert rollouts for the insertion env tests."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)

from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert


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
