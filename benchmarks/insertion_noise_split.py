"""Which half of the insertion noise costs a trained policy its success: action noise or observation noise?

Evaluates one checkpoint through LeRobot's eval code on the same seeds as the Table II runs (100000, ...)
in four envs that differ only in the noise: none, the action half of the level, the observation half
(including the F/T sensor), and the full level (`noise.split_noise`). The physics, expert, reward and
success rule are those of `--env.type=bimanual_insertion`.

    python benchmarks/insertion_noise_split.py --checkpoint outputs/bench_runs/.../010000/pretrained_model \\
        --name w64_b128_h16_24_4_t0_seed0_10k [--level low] [--episodes 50] [--override n_action_steps=2]

Writes `<out>/insertion/noise_split/<name>.json`; `benchmarks/report.py` renders it.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL, registers the gym id and the env type)
from lerobot_tcfmp.benchmarking.checkpoint_eval import EVAL_START_SEED, evaluate_in_env
from lerobot_tcfmp.benchmarking.insertion import checkpoint_obs_type
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.data.atomic import write_json_atomic
from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH
from lerobot_tcfmp.envs.bimanual_insertion.noise import NOISE_LEVELS, split_noise

logger = logging.getLogger("insertion_noise_split")


def noise_conditions(level: str) -> dict:
    """Condition -> the env's `noise` argument."""
    action, observation = split_noise(NOISE_LEVELS[level])
    return {"none": "none", "action": action, "observation": observation, "both": level}


def env_factory(noise):
    """A `make_envs` for `evaluate_in_env`: LeRobot's vector env of the insertion env with `noise`."""

    def make_envs(cfg, n_envs):
        import gymnasium as gym
        from gymnasium.vector import AutoresetMode

        kwargs = dict(cfg.gym_kwargs, noise=noise)

        def one():
            return gym.make(cfg.gym_id, disable_env_checker=cfg.disable_env_checker, **kwargs)

        return {cfg.type: {0: gym.vector.SyncVectorEnv([one] * n_envs, autoreset_mode=AutoresetMode.SAME_STEP)}}

    return make_envs


def parse_override(text: str) -> tuple[str, object]:
    """`field=value`, the value read as JSON where it parses (numbers, true/false, null), else as a string."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--override takes field=value, got {text!r}")
    field, value = text.split("=", 1)
    try:
        return field, json.loads(value)
    except json.JSONDecodeError:
        return field, value


def add_checkpoint_rollout_args(p: argparse.ArgumentParser, episodes: int) -> None:
    """The arguments of a diagnostic that rolls one checkpoint out on the evaluation seeds (shared with
    `insertion_failures.py`)."""
    p.add_argument("--checkpoint", type=Path, required=True, help="a pretrained_model folder")
    p.add_argument("--name", required=True, help="result file stem (say which run and step)")
    p.add_argument("--episodes", type=int, default=episodes)
    p.add_argument("--eval-batch-size", type=int, default=10)
    p.add_argument("--episode-length", type=int, default=EPISODE_LENGTH)
    p.add_argument("--instruction", default="P1", help="the env's instruction (P1..P4 or a sentence)")
    p.add_argument(
        "--override", type=parse_override, action="append", default=[], help="policy config field=value (repeat)"
    )
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_checkpoint_rollout_args(p, episodes=50)
    p.add_argument("--level", default="low", choices=[k for k in NOISE_LEVELS if k != "none"])
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if not (args.checkpoint / "config.json").is_file():
        raise SystemExit(f"{args.checkpoint} holds no config.json: pass a checkpoint's pretrained_model folder")
    from lerobot_tcfmp.envs.configs import BimanualInsertionEnvConfig

    env_cfg = BimanualInsertionEnvConfig(
        noise=args.level,
        obs_type=checkpoint_obs_type(args.checkpoint),
        instruction=args.instruction,
        episode_length=args.episode_length,
    )
    overrides = dict(args.override)
    path = args.out / "insertion" / "noise_split" / f"{args.name}.json"
    result = {
        "benchmark": "insertion_noise_split",
        "command": ["python", "benchmarks/insertion_noise_split.py", *(argv if argv is not None else sys.argv[1:])],
        "checkpoint": str(args.checkpoint),
        "level": args.level,
        "episodes": args.episodes,
        "start_seed": EVAL_START_SEED,
        "policy_overrides": overrides,
        "conditions": {},
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    for condition, noise in noise_conditions(args.level).items():
        r = evaluate_in_env(
            args.checkpoint,
            env_cfg,
            n_episodes=args.episodes,
            batch_size=args.eval_batch_size,
            start_seed=EVAL_START_SEED,
            policy_overrides=overrides,
            make_envs=env_factory(noise),
        )
        result["conditions"][condition] = {
            k: r[k] for k in ("pc_success", "avg_sum_reward", "eval_ep_s", "successes", "sum_rewards", "seeds")
        }
        logger.info("%s: %.0f %% success, mean return %.1f", condition, r["pc_success"], r["avg_sum_reward"])
    write_json_atomic(path, result)
    logger.info("Wrote %s", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
