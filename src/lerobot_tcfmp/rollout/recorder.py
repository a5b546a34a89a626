"""Per-episode recording inside LeRobot's rollout: a gym wrapper keyed by the reset seed.

LeRobot's rollout resets a vector env with explicit seeds and then keeps stepping finished sub-envs
(autoreset, seedless) until all are done. Only the steps from a seeded reset to the first termination or
truncation belong to the episode; the rest is ignored, as LeRobot's own metrics ignore it. A subclass says
what to record through two hooks, `start_episode` and `record_step`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import gymnasium as gym


class SeededEpisodeRecorder(gym.Wrapper):
    """`episodes[seed]` = a dict with `seed`, `steps`, `done` and what the hooks add, one per seeded reset."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.episodes: dict[int, dict] = {}
        self._current: dict | None = None

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._current = None
        if seed is not None:
            self._current = {"seed": int(seed), "steps": 0, "done": False}
            self.episodes[int(seed)] = self._current
            self.start_episode(self._current, obs, info)
        return obs, info

    def step(self, action):
        out = self.env.step(action)
        rec = self._current
        if rec is not None and not rec["done"]:
            rec["steps"] += 1
            obs, reward, terminated, truncated, info = out
            self.record_step(rec, action, obs, reward, info)
            rec["done"] = bool(terminated or truncated)
        return out

    def start_episode(self, rec: dict, obs, info: dict) -> None:
        """Called after a seeded reset with the episode's record."""

    def record_step(self, rec: dict, action, obs, reward: float, info: dict) -> None:
        """Called after each step of the episode, up to and including the one that ends it."""


def make_recording_vector_env(
    env_cfg, n_envs: int, *, wrap: Callable[[gym.Env], SeededEpisodeRecorder], recorders: list
) -> dict:
    """LeRobot's `make_env` return value (`{env type: {0: SyncVectorEnv}}`, same-step autoreset) of
    `gym.make(env_cfg.gym_id, **env_cfg.gym_kwargs)` envs wrapped by `wrap`; each wrapper is appended to
    `recorders`, where the caller reads its `episodes` after the rollout."""
    from gymnasium.vector import AutoresetMode

    namespace, sep, _ = env_cfg.gym_id.partition("/")
    if sep:  # the package that registers the id ("gym_pusht/PushT-v0"), as LeRobot's make_env imports it
        importlib.import_module(namespace)

    def make_one():
        env = wrap(gym.make(env_cfg.gym_id, disable_env_checker=env_cfg.disable_env_checker, **env_cfg.gym_kwargs))
        recorders.append(env)
        return env

    vec = gym.vector.SyncVectorEnv([make_one] * n_envs, autoreset_mode=AutoresetMode.SAME_STEP)
    return {env_cfg.type: {0: vec}}


def record_rollouts(
    pretrained_dir,
    env_cfg,
    wrap: Callable[[gym.Env], SeededEpisodeRecorder],
    *,
    n_episodes: int,
    start_seed: int,
    batch_size: int,
    device: str = "cpu",
    policy_overrides: dict | None = None,
) -> tuple[list[dict], dict]:
    """Roll the policy in `pretrained_dir` out through LeRobot's eval code (`checkpoint_eval.evaluate_in_env`)
    in `env_cfg`'s envs wrapped by `wrap`; return each seed's record in seed order and LeRobot's numbers.
    `policy_overrides` replaces saved config fields for this rollout only, as in `evaluate_in_env`.

    Raises:
        RuntimeError: if a record's `success` (when the wrapper keeps one) disagrees with LeRobot's.
    """
    from lerobot_tcfmp.rollout.evaluate import evaluate_in_env

    recorders: list[SeededEpisodeRecorder] = []
    numbers = evaluate_in_env(
        pretrained_dir,
        env_cfg,
        n_episodes=n_episodes,
        batch_size=batch_size,
        start_seed=start_seed,
        device=device,
        policy_overrides=policy_overrides,
        make_envs=lambda cfg, n_envs: make_recording_vector_env(cfg, n_envs, wrap=wrap, recorders=recorders),
    )
    recorded = {seed: rec for r in recorders for seed, rec in r.episodes.items()}
    records = []
    for seed, success in zip(numbers["seeds"], numbers["successes"], strict=True):
        rec = recorded[seed]
        if "success" in rec and rec["success"] != bool(success):
            raise RuntimeError(f"seed {seed}: the recorded success {rec['success']} disagrees with LeRobot's {success}")
        records.append(rec)
    return records, numbers
