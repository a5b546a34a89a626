"""How long can a plan of the insertion run open-loop? The scripted expert, re-planning only every k steps
(issue 14 diagnostic).

A chunked policy (H_a > 1) executes each chunk of actions without looking at the env in between, while the
env's action noise perturbs every step. Whether that alone costs success is measured here without any
learned model: every k steps the expert plans the next k actions from the true state, on a noise-free copy
of the env (`BimanualInsertionEnv.noise_free_copy`), and those k actions are then executed in the noisy env
without feedback. k = 1 is the expert as it records the demonstrations.

    python benchmarks/insertion_open_loop.py [--noise low high] [--chunks 1 4 8 16 24 48] [--episodes 50]

Writes `<out>/insertion/open_loop.json`; `benchmarks/report.py` renders the table.
"""

from __future__ import annotations

import argparse
import copy
import logging
import sys
import time
from pathlib import Path

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from lerobot_tcfmp.benchmarking.checkpoint_eval import EVAL_START_SEED
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.data.atomic import write_json_atomic
from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH
from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

logger = logging.getLogger("insertion_open_loop")


def plan(env: BimanualInsertionEnv, expert: InsertionExpert, k: int) -> list:
    """The expert's next `k` actions (fewer if the plan seats the adapter), planned on a noise-free copy of
    `env` with a copy of the expert's state; `env` and `expert` are left as they were."""
    sim, planner, actions = env.noise_free_copy(), copy.deepcopy(expert), []
    for _ in range(k):
        a = sim.clip_action(planner.act(sim))
        actions.append(a)
        if sim.step(a)[2]:
            break
    return actions


def open_loop_episode(env: BimanualInsertionEnv, expert: InsertionExpert, k: int, seed: int, max_steps: int) -> dict:
    """One episode in which the expert re-plans every `k` steps; returns success and length. The expert's
    own state (its integral term) follows the executed trajectory: it is advanced on the real env at each
    executed step, as in the demonstrations."""
    env.reset(seed=seed)
    expert.reset()
    n, info = 0, {}
    while n < max_steps:
        chunk = plan(env, expert, k)
        for a in chunk:
            expert.act(env)  # the integral term sees the executed state, as when the expert drives the env
            _, _, terminated, truncated, info = env.step(a)
            n += 1
            if terminated or truncated or n >= max_steps:
                return {"seed": seed, "success": bool(info.get("is_success")), "steps": n}
    return {"seed": seed, "success": bool(info.get("is_success")), "steps": n}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--noise", nargs="+", default=["low", "high"], choices=["none", "low", "high"])
    p.add_argument("--chunks", nargs="+", type=int, default=[1, 4, 8, 16, 24, 48], help="open-loop lengths k")
    p.add_argument("--episodes", type=int, default=50, help="episodes per (noise, k), seeds 100000...")
    p.add_argument("--max-steps", type=int, default=EPISODE_LENGTH)
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if min(args.chunks) < 1:
        raise SystemExit(f"--chunks must be >= 1, got {args.chunks}")
    rows = []
    for noise in args.noise:
        env = BimanualInsertionEnv(obs_type="state", noise=noise)
        for k in args.chunks:
            t0 = time.perf_counter()
            eps = [
                open_loop_episode(env, InsertionExpert(), k, EVAL_START_SEED + i, args.max_steps)
                for i in range(args.episodes)
            ]
            row = {
                "noise": noise,
                "k": k,
                "episodes": args.episodes,
                "successes": sum(e["success"] for e in eps),
                "mean_steps": sum(e["steps"] for e in eps) / len(eps),
                "seconds": time.perf_counter() - t0,
            }
            rows.append(row)
            logger.info("noise %s, k = %d: %d / %d", noise, k, row["successes"], args.episodes)
        env.close()
    result = {
        "benchmark": "insertion_open_loop",
        "command": ["python", "benchmarks/insertion_open_loop.py", *(argv if argv is not None else sys.argv[1:])],
        "start_seed": EVAL_START_SEED,
        "max_steps": args.max_steps,
        "rows": rows,
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    write_json_atomic(args.out / "insertion" / "open_loop.json", result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
