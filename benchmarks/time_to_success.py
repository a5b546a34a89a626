"""Why do PushT episodes fail? Time to success of a main-job checkpoint against the demonstrations' lengths.

gym-pusht ends an episode at 300 steps (LeRobot's `episode_length`). This rolls the main job's last
checkpoint out through LeRobot's eval code with a longer limit (default 1000 steps) and records, per
episode, the first step at which the block covers the goal (> 95 %, gym-pusht's success rule) and at
which gym-pusht's reward (coverage / 0.95) first reaches 0.5 and 0.9, the mean
distance between the commanded target and the agent (`|action_t - agent_pos_t|`, px: how far the PD
target leads the agent) and the mean agent speed (px per step). The demonstrations the run was trained on
(`<run>/data`) give the same two motion numbers and their episode lengths, and the PushT zarr their own
reward milestones (the env put into each stored state). A policy that reaches the goal
in every episode given time, but needs more than 300 steps in some, fails those by time-out, not by
pushing the block somewhere else.

    python benchmarks/time_to_success.py --run outputs/pusht_main_state_drop0_seed0 --recipe drop0 --seed 0
    python benchmarks/time_to_success.py --run R --recipe drop0 --seed 0 --override guidance_scale=1.0

Writes `<out>/recipe/time_to_success/<recipe>/seed<S>[_<label>].json` atomically; skips an existing file.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("TQDM_DISABLE", "1")

import numpy as np  # noqa: E402

from lerobot_tcfmp.benchmarking.checkpoint_eval import EVAL_START_SEED  # noqa: E402
from lerobot_tcfmp.benchmarking.episode_recorder import (  # noqa: E402
    SeededEpisodeRecorder,
    make_recording_vector_env,
)
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info  # noqa: E402
from lerobot_tcfmp.benchmarking.pusht import PUSHT_EPISODE_LENGTH, evaluate_checkpoint, make_pusht_env_config  # noqa: E402
from lerobot_tcfmp.data.atomic import write_json_atomic  # noqa: E402

logger = logging.getLogger("time_to_success")
LIMITS = (200, 300, 400, 600, 1000)  # success within L steps, reported for each L <= --episode-length
MILESTONES = (0.5, 0.9)  # gym-pusht's reward (coverage / 0.95): the first step reaching each, per episode


class SuccessTimeRecorder(SeededEpisodeRecorder):
    """Per episode: the first step with `info["is_success"]`, and the agent's lead and speed per step."""

    def start_episode(self, rec: dict, obs, info: dict) -> None:
        rec.update(success_step=0 if info.get("is_success") else None, lead_sum=0.0, speed_sum=0.0)
        rec["reward_steps"] = dict.fromkeys(map(str, MILESTONES))
        self._agent = np.asarray(obs["agent_pos"], dtype=np.float64)

    def record_step(self, rec: dict, action, obs, reward: float, info: dict) -> None:
        agent = np.asarray(obs["agent_pos"], dtype=np.float64)
        rec["lead_sum"] += float(np.linalg.norm(np.asarray(action, dtype=np.float64) - self._agent))
        rec["speed_sum"] += float(np.linalg.norm(agent - self._agent))
        self._agent = agent
        if rec["success_step"] is None and info.get("is_success"):
            rec["success_step"] = rec["steps"]
        for m in MILESTONES:
            if rec["reward_steps"][str(m)] is None and reward >= m:
                rec["reward_steps"][str(m)] = rec["steps"]


def demo_motion(data_root: Path) -> dict:
    """Episode lengths (frames), mean lead `|action_t - state_t|` and mean speed of the converted demos."""
    import pyarrow.parquet as pq

    tables = [pq.read_table(p) for p in sorted((data_root / "data").rglob("*.parquet"))]
    col = {
        k: np.concatenate([np.stack(t.column(k).to_numpy(zero_copy_only=False)) for t in tables])
        for k in ("observation.state", "action", "episode_index")
    }
    state, action, episode = col["observation.state"], col["action"], col["episode_index"]
    lengths = np.bincount(episode)
    lengths = lengths[lengths > 0]
    same_episode = episode[1:] == episode[:-1]
    speed = np.linalg.norm(np.diff(state, axis=0), axis=1)[same_episode]
    return {
        "episodes": int(len(lengths)),
        "length_median": float(np.median(lengths)),
        "length_p90": float(np.percentile(lengths, 90)),
        "length_max": int(lengths.max()),
        "lead_mean": float(np.linalg.norm(action - state, axis=1).mean()),
        "speed_mean": float(speed.mean()),
    }


def demo_reward_milestones(zarr: Path | None = None, max_episodes: int | None = None) -> dict:
    """The demonstrations' own first frame at reward 0.5, 0.9 and success (gym-pusht's coverage of the
    goal at each stored state, `pusht_data_check.demo_coverages`): medians over the episodes that got there."""
    import gym_pusht  # noqa: F401  (registers the env)
    import gymnasium as gym
    from pusht_data_check import demo_coverages

    from lerobot_tcfmp.data.pusht_source import PushTZarr

    env = gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos")
    env.reset(seed=0)
    threshold = env.unwrapped.success_threshold
    coverages = demo_coverages(PushTZarr(zarr), env, max_episodes)
    env.close()
    # gym-pusht's reward is clip(coverage / threshold, 0, 1)
    hits = {str(m): [np.minimum(c / threshold, 1.0) >= m for c in coverages] for m in MILESTONES}
    hits["success"] = [c > threshold for c in coverages]
    return {
        key: _reached([int(np.argmax(h)) if h.any() else None for h in per_episode])
        for key, per_episode in hits.items()
    }


def _reached(first_steps: list[int | None]) -> dict:
    """Per episode the first step at a milestone (None: never): the share that got there, their median step."""
    hit = [s for s in first_steps if s is not None]
    return {"pc_reached": 100.0 * len(hit) / len(first_steps), "step_median": statistics.median(hit) if hit else None}


def summarise(episodes: list[dict], episode_length: int) -> dict:
    steps = [e["success_step"] for e in episodes]
    reached = [s for s in steps if s is not None]
    return {
        "pc_success_within": {
            str(lim): 100.0 * sum(s <= lim for s in reached) / len(steps) for lim in LIMITS if lim <= episode_length
        },
        "success_step_median": statistics.median(reached) if reached else None,
        "reward_milestones": {str(m): _reached([e["reward_steps"][str(m)] for e in episodes]) for m in MILESTONES},
        "lead_mean": float(np.mean([e["lead_sum"] / max(e["steps"], 1) for e in episodes])),
        "speed_mean": float(np.mean([e["speed_sum"] / max(e["steps"], 1) for e in episodes])),
    }


def _parse_override(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"--override takes field=value, got {text!r}")
    try:
        return key, json.loads(value)  # numbers, true/false, lists
    except json.JSONDecodeError:
        return key, value  # a bare string, e.g. solver=euler


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", type=Path, required=True, help="a main-job output dir (train/ and data/)")
    p.add_argument("--recipe", required=True)
    p.add_argument("--seed", type=int, required=True, help="the run's training seed (names the result file)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--episode-length", type=int, default=1000)
    p.add_argument("--start-seed", type=int, default=EVAL_START_SEED)
    p.add_argument("--override", type=_parse_override, action="append", default=[], metavar="FIELD=VALUE")
    p.add_argument("--zarr", type=Path, default=None, help="the run's PushT zarr (default: the offline copy)")
    p.add_argument("--label", default="", help="suffix of the result file, e.g. for an --override")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks" / "results")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)

    name = f"seed{args.seed}" + (f"_{args.label}" if args.label else "")
    out = args.out / "recipe" / "time_to_success" / args.recipe / f"{name}.json"
    if out.is_file():
        logger.info("%s exists: nothing to do", out)
        return 0
    model_dir = args.run / "train" / "checkpoints" / "last" / "pretrained_model"
    if not (model_dir / "config.json").is_file():
        raise SystemExit(f"no finished main-job run in {args.run} (no {model_dir}/config.json)")
    recorders: list[SuccessTimeRecorder] = []
    env_cfg = make_pusht_env_config("state", episode_length=args.episode_length)
    numbers = evaluate_checkpoint(
        model_dir,
        "state",
        n_episodes=args.episodes,
        start_seed=args.start_seed,
        episode_length=args.episode_length,
        env_cfg=env_cfg,
        policy_overrides=dict(args.override) or None,
        make_envs=lambda cfg, n_envs: make_recording_vector_env(
            cfg, n_envs, wrap=SuccessTimeRecorder, recorders=recorders
        ),
    )
    recorded = {seed: rec for r in recorders for seed, rec in r.episodes.items()}
    episodes = [recorded[seed] for seed in numbers["seeds"]]
    for rec, success in zip(episodes, numbers["successes"], strict=True):
        if (rec["success_step"] is not None) != bool(success):
            raise RuntimeError(f"seed {rec['seed']}: recorded success disagrees with LeRobot's ({success})")
    result = {
        "benchmark": "time_to_success",
        "recipe": args.recipe,
        "seed": args.seed,
        "label": args.label,
        "overrides": dict(args.override),
        "run": str(args.run),
        "episode_length": args.episode_length,
        "standard_episode_length": PUSHT_EPISODE_LENGTH,
        "start_seed": args.start_seed,
        "n_episodes": numbers["n_episodes"],
        "pc_success": numbers["pc_success"],
        "eval_ep_s": numbers["eval_ep_s"],
        "success_steps": [e["success_step"] for e in episodes],
        "reward_steps": [e["reward_steps"] for e in episodes],
        **summarise(episodes, args.episode_length),
        "demos": {**demo_motion(args.run / "data"), "reward_milestones": demo_reward_milestones(args.zarr)},
        "machine": machine_info("cpu"),
        "git": git_info(),
        "created_utc": datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ"),
    }
    write_json_atomic(out, result)
    logger.info(
        "Wrote %s: success within %s steps; median %s steps (demos %s)",
        out,
        result["pc_success_within"],
        result["success_step_median"],
        result["demos"]["length_median"],
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
