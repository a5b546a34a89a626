"""Reference returns of the bimanual insertion task: a do-nothing policy and the scripted expert, per seed.

The normalised return (docs/bimanual_insertion.md, `lerobot_tcfmp.benchmarking.insertion.normalised_return`)
of a policy evaluated on seeds S is
    100 x (mean return on S - do-nothing mean on S) / (expert mean on S - do-nothing mean on S),
so it needs both references on exactly the evaluation seeds of `insertion_comparison.py` (100000, ...),
rolled out in the same env (`gym.make` with the eval's episode length and noise). Do-nothing = the
all-zeros action (no motion commanded; the env's action noise still acts, as on every policy). The
expert is privileged (it reads the simulator), so it steps the env directly, not through a policy, with its
actions within the robot's per-step limits (`clip_action`), as the demonstrations record them.

    python benchmarks/insertion_reference.py --noise low            # 100 seeds, ~3 min per level on 2 cores
    python benchmarks/insertion_reference.py --noise high --quick --out /tmp/ref
Writes `<out>/insertion/reference_<noise>.json`.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import time
from pathlib import Path

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL, registers the gym id)
from lerobot_tcfmp.benchmarking.insertion import NOISES
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED

logger = logging.getLogger("insertion_reference")

DEFAULT_EPISODES = 100
QUICK = {"episodes": 2, "episode_length": 30}


def rollout_returns(noise: str, seeds: list[int], episode_length: int, policy: str) -> dict:
    """Per-seed return (sum of rewards up to the end of the episode), success and length."""
    import gymnasium as gym
    import numpy as np

    from lerobot_tcfmp.envs import BIMANUAL_INSERTION_ID
    from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

    env = gym.make(BIMANUAL_INSERTION_ID, obs_type="state", noise=noise, max_episode_steps=episode_length)
    expert = InsertionExpert()
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    returns, successes, lengths = [], [], []
    t0 = time.perf_counter()
    for seed in seeds:
        env.reset(seed=seed)
        expert.reset()
        total, info, n = 0.0, {}, 0
        while True:
            action = env.unwrapped.clip_action(expert.act(env.unwrapped)) if policy == "expert" else zero
            _, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            n += 1
            if terminated or truncated:
                break
        returns.append(total)
        successes.append(bool(info.get("is_success", False)))
        lengths.append(n)
    env.close()
    return {
        "returns": returns,
        "successes": successes,
        "lengths": lengths,
        "mean_return": statistics.fmean(returns),
        "pc_success": 100.0 * sum(successes) / len(seeds),
        "wall_s": time.perf_counter() - t0,
    }


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--noise", required=True, choices=NOISES)
    p.add_argument("--episodes", type=int, default=None, help=f"seeds from --start-seed (default {DEFAULT_EPISODES})")
    p.add_argument("--start-seed", type=int, default=EVAL_START_SEED)
    p.add_argument("--episode-length", type=int, default=None, help=f"step limit (default {EPISODE_LENGTH})")
    p.add_argument("--quick", action="store_true", help=f"smoke test {QUICK}; flagged quick, never a reference")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = p.parse_args(argv)
    episodes = args.episodes or (QUICK["episodes"] if args.quick else DEFAULT_EPISODES)
    length = args.episode_length or (QUICK["episode_length"] if args.quick else EPISODE_LENGTH)
    seeds = list(range(args.start_seed, args.start_seed + episodes))
    reference = {
        "noise": args.noise,
        "quick": args.quick,
        "seeds": seeds,
        "episode_length": length,
        "command": ["python", "benchmarks/insertion_reference.py", *argv],
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    for policy, key in (("zero", "do_nothing"), ("expert", "expert")):
        reference[key] = rollout_returns(args.noise, seeds, length, policy)
        logger.info(
            "%s, noise %s: mean return %.2f, success %.0f%% over %d seeds (%.1f s)",
            key,
            args.noise,
            reference[key]["mean_return"],
            reference[key]["pc_success"],
            episodes,
            reference[key]["wall_s"],
        )
    path = args.out / "insertion" / f"reference_{args.noise}.json"
    write_json_atomic(path, reference)
    logger.info("Wrote %s", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
