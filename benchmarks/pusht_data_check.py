"""Do the evaluation observations match the training ones? Four checks of the PushT state data.

1. Converter vs env: every frame of the converted dataset (`observation.state`,
   `observation.environment_state`) against gym-pusht's own observation with the env put into the
   stored state (`set_env_to_state`): the largest absolute difference, in pixels.
2. Action pairing: from stored state t, with the agent's velocity set to its finite difference
   (state t - state t-1) / 0.1 s (the data holds no velocities; with zero velocity a later action
   would make up for the lost momentum and bias the test), step gym-pusht once with action t + k for
   k in -2..2 and compare the resulting agent position with stored state t + 1. If action t is the
   command given at observation t (as in `lerobot/pusht`), k = 0 has the smallest error.
3. Start-state coverage: the initial observations of the evaluation seeds (100000 + i, as the
   benchmarks roll out) after LeRobot's MIN_MAX normalisation with the dataset's stats: the share of
   values outside [-1, 1], and each evaluation start's distance to the nearest demonstration start
   beside the demonstrations' own leave-one-out nearest-neighbour distance.
4. How close the demonstrations get to the goal: gym-pusht's coverage of the goal at every stored frame,
   per episode its largest value, against the success rule (coverage > 0.95) the evaluation applies; and
   the coverage one step past the data (the last stored action applied to the last stored state).

    python benchmarks/pusht_data_check.py --dataset outputs/bench_data/state \
        --out benchmarks/results/pusht_data_check.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")


CONTROL_DT = 0.1  # gym-pusht and the demonstrations run at 10 Hz


def _load_converted(root: Path) -> dict[str, np.ndarray]:
    import pyarrow.parquet as pq

    tables = [pq.read_table(p) for p in sorted((root / "data").rglob("*.parquet"))]
    cols = {}
    for key in ("observation.state", "observation.environment_state", "action", "episode_index", "frame_index"):
        cols[key] = np.concatenate([np.stack(t.column(key).to_numpy(zero_copy_only=False)) for t in tables])
    stats = json.loads((root / "meta" / "stats.json").read_text())
    cols["stats"] = stats
    return cols


def _normalise(x: np.ndarray, stats: dict, key: str) -> np.ndarray:
    lo, hi = np.asarray(stats[key]["min"], dtype=np.float64), np.asarray(stats[key]["max"], dtype=np.float64)
    return 2 * (x - lo) / np.maximum(hi - lo, 1e-8) - 1


def converter_vs_env(data: dict, source, env, max_frames: int | None) -> dict:
    from lerobot_tcfmp.data.pusht_keypoints import set_env_to_state

    n = len(source.state) if max_frames is None else min(max_frames, len(source.state))
    max_agent, max_kp = 0.0, 0.0
    for i in range(n):
        set_env_to_state(env, source.state[i])
        obs = env.unwrapped.get_obs()
        max_agent = max(max_agent, float(np.abs(obs["agent_pos"] - data["observation.state"][i]).max()))
        max_kp = max(max_kp, float(np.abs(obs["environment_state"] - data["observation.environment_state"][i]).max()))
    action_diff = float(np.abs(data["action"][:n] - source.action[:n]).max())
    return {
        "frames": n,
        "max_abs_diff_agent_pos_px": max_agent,
        "max_abs_diff_keypoints_px": max_kp,
        "max_abs_diff_action_px": action_diff,
    }


def action_pairing(source, env, episodes: int, shifts=(-2, -1, 0, 1, 2)) -> dict:
    from lerobot_tcfmp.data.pusht_keypoints import set_env_to_state

    errors = {k: {"agent": [], "block": []} for k in shifts}
    hold = {"agent": [], "block": []}
    for ep in range(episodes):
        start, end = source.episode_bounds(ep)
        for t in range(start + 2, end - 3):
            target = source.state[t + 1]
            for k in (*shifts, None):
                env.reset(seed=0)
                set_env_to_state(env, source.state[t])
                env.unwrapped.agent.velocity = tuple(
                    float(v) for v in (source.state[t, :2] - source.state[t - 1, :2]) / CONTROL_DT
                )
                action = source.state[t, :2] if k is None else source.action[t + k]
                env.step(np.asarray(action, dtype=np.float64))
                agent = float(np.linalg.norm(np.asarray(env.unwrapped.agent.position) - target[:2]))
                block = float(np.linalg.norm(np.asarray(env.unwrapped.block.position) - target[2:4]))
                bucket = hold if k is None else errors[k]
                bucket["agent"].append(agent)
                bucket["block"].append(block)
    summary = {
        str(k): {
            "median_agent_error_px": float(np.median(v["agent"])),
            "mean_agent_error_px": float(np.mean(v["agent"])),
            "median_block_error_px": float(np.median(v["block"])),
        }
        for k, v in errors.items()
    }
    summary["hold_position"] = {
        "median_agent_error_px": float(np.median(hold["agent"])),
        "mean_agent_error_px": float(np.mean(hold["agent"])),
        "median_block_error_px": float(np.median(hold["block"])),
    }
    best = min(shifts, key=lambda k: summary[str(k)]["mean_agent_error_px"])
    return {"episodes": episodes, "transitions": len(hold["agent"]), "by_shift": summary, "best_shift": best}


def demo_coverages(source, env, max_episodes: int | None = None) -> list[np.ndarray]:
    """Per demonstration episode, gym-pusht's coverage of the goal at every stored frame (the env put into
    each stored state with `set_env_to_state`, whose placement check 2's block errors confirm)."""
    from lerobot_tcfmp.data.pusht_keypoints import set_env_to_state

    pusht = env.unwrapped
    n = source.num_episodes if max_episodes is None else min(max_episodes, source.num_episodes)
    out = []
    for ep in range(n):
        start, end = source.episode_bounds(ep)
        cov = []
        for t in range(start, end):
            set_env_to_state(env, source.state[t])
            cov.append(pusht._get_coverage())
        out.append(np.asarray(cov))
    return out


def demo_goal_coverage(source, env) -> dict:
    """How close the demonstrations themselves get to gym-pusht's success rule (coverage > threshold)."""
    from lerobot_tcfmp.data.pusht_keypoints import set_env_to_state

    coverages = demo_coverages(source, env)
    best, last = np.array([c.max() for c in coverages]), np.array([c[-1] for c in coverages])
    pusht = env.unwrapped
    threshold = float(pusht.success_threshold)
    # One step past the data: the last stored action applied to the last stored state, the velocities
    # set to their finite differences as in check 2 (the data holds none).
    after = []
    for ep in range(source.num_episodes):
        t = source.episode_bounds(ep)[1] - 1
        set_env_to_state(env, source.state[t])
        pusht.agent.velocity = tuple(map(float, (source.state[t, :2] - source.state[t - 1, :2]) / CONTROL_DT))
        pusht.block.velocity = tuple(map(float, (source.state[t, 2:4] - source.state[t - 1, 2:4]) / CONTROL_DT))
        pusht.block.angular_velocity = float(source.state[t, 4] - source.state[t - 1, 4]) / CONTROL_DT
        env.step(source.action[t])
        after.append(pusht._get_coverage())
    after = np.array(after)
    q = (0.0, 0.1, 0.5, 0.9, 1.0)
    return {
        "episodes": len(best),
        "success_threshold": threshold,
        "max_coverage_quantiles": dict(zip(map(str, q), np.quantile(best, q).round(4).tolist(), strict=True)),
        "last_frame_coverage_median": float(np.median(last)),
        "share_reaching_threshold": float((best > threshold).mean()),
        "share_above_0.9": float((best > 0.9).mean()),
        "after_last_action_coverage_median": float(np.median(after)),
        "after_last_action_share_reaching_threshold": float((after > threshold).mean()),
    }


def start_coverage(data: dict, env, n_seeds: int, start_seed: int) -> dict:
    stats = data["stats"]
    first = data["frame_index"] == 0

    def features(state, env_state):
        return np.concatenate(
            [
                _normalise(state, stats, "observation.state"),
                _normalise(env_state, stats, "observation.environment_state"),
            ],
            axis=-1,
        )

    demo = features(
        data["observation.state"][first].astype(np.float64),
        data["observation.environment_state"][first].astype(np.float64),
    )
    eval_obs = []
    for s in range(start_seed, start_seed + n_seeds):
        obs, _ = env.reset(seed=s)
        eval_obs.append((obs["agent_pos"], obs["environment_state"]))
    ev = features(np.stack([o[0] for o in eval_obs]), np.stack([o[1] for o in eval_obs]))
    d_eval = np.linalg.norm(ev[:, None] - demo[None], axis=-1).min(axis=1)
    d_demo = np.linalg.norm(demo[:, None] - demo[None], axis=-1)
    np.fill_diagonal(d_demo, np.inf)
    d_demo = d_demo.min(axis=1)
    all_frames = features(
        data["observation.state"].astype(np.float64), data["observation.environment_state"].astype(np.float64)
    )
    d_any = np.linalg.norm(ev[:, None] - all_frames[None], axis=-1).min(axis=1)
    return {
        "eval_seeds": [start_seed, start_seed + n_seeds - 1],
        "demo_starts": int(first.sum()),
        "eval_share_outside_unit_box": float((np.abs(ev) > 1).mean()),
        "eval_share_starts_with_any_value_outside": float((np.abs(ev) > 1).any(axis=1).mean()),
        "eval_max_abs_normalised": float(np.abs(ev).max()),
        "nn_dist_eval_start_to_demo_start": {
            "median": float(np.median(d_eval)),
            "p90": float(np.quantile(d_eval, 0.9)),
        },
        "nn_dist_demo_start_to_other_demo_start": {
            "median": float(np.median(d_demo)),
            "p90": float(np.quantile(d_demo, 0.9)),
        },
        "nn_dist_eval_start_to_any_demo_frame": {
            "median": float(np.median(d_any)),
            "p90": float(np.quantile(d_any, 0.9)),
        },
    }


def main(argv=None) -> int:
    import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
    import gymnasium as gym

    from lerobot_tcfmp.data.pusht_source import PushTZarr

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset", type=Path, required=True, help="converted state dataset root")
    p.add_argument("--zarr", type=Path, default=None, help="PushT zarr (default: the offline copy)")
    p.add_argument("--pairing-episodes", type=int, default=20)
    p.add_argument("--eval-seeds", type=int, default=100)
    p.add_argument("--max-frames", type=int, default=None, help="limit check 1 to the first N frames")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)

    t0 = time.perf_counter()
    source = PushTZarr(args.zarr)
    data = _load_converted(args.dataset)
    env = gym.make("gym_pusht/PushT-v0", obs_type="environment_state_agent_pos")
    env.reset(seed=0)
    result = {
        "converter_vs_env": converter_vs_env(data, source, env, args.max_frames),
        "action_pairing": action_pairing(source, env, args.pairing_episodes),
        "start_coverage": start_coverage(data, env, args.eval_seeds, 100_000),
        "demo_goal_coverage": demo_goal_coverage(source, env),
        "wall_s": None,
    }
    env.close()
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    tmp.replace(args.out)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
