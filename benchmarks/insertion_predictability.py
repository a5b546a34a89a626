"""How predictable is the insertion expert's action from what a policy sees? A diagnostic of the task.

Rolls the scripted expert out on the demonstration seeds (0, 1, ...) at a noise level, recording at every step
the observation the env emits (noisy), the same state without observation noise
(`BimanualInsertionEnv.noise_free_state`), the step index and the expert's action as the demonstrations store
it (within the per-step limits, `clip_action`). Then fits, on the first
episodes, a ridge regression from the last H_o observations (stacked, episode start padded by repetition as
LeRobot's dataset does) to the action, and reports the mean absolute error of the predicted position deltas dp
on the held-out episodes, per axis, split into the carry (steps before the reference's descent) and the
insertion (the rest). A linear map is a floor for a learned policy only in this sense: it shows how much of the
label is explained by a linear filter of the history, and how much observation noise (noisy vs noise-free)
and the unobserved clock (noise-free + step index) add.

    python benchmarks/insertion_predictability.py --noise low         # ~1 min on 2 cores
    python benchmarks/insertion_predictability.py --noise low --episodes 6 --test-episodes 2 --out /tmp/res

Writes `<out>/insertion/predictability_<noise>.json`; `benchmarks/report.py` renders it.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL, registers the gym id)
from lerobot_tcfmp.benchmarking.insertion import NOISES
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.data.atomic import write_json_atomic
from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH

logger = logging.getLogger("insertion_predictability")

DP = np.r_[6:9, 15:18]  # the action's position deltas (left, right); the rest is the 6D rotations
SOURCES = ("noisy", "noise-free", "noise-free + step")


def record(noise: str, episodes: int, episode_length: int) -> dict[str, np.ndarray]:
    """Expert rollouts on seeds 0..episodes-1: noisy and noise-free states, actions, step index, episode,
    and whether the step belongs to the carry."""
    from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
    from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

    env, expert = BimanualInsertionEnv(obs_type="state", noise=noise), InsertionExpert()
    rows: dict[str, list] = {k: [] for k in ("noisy", "clean", "action", "step", "episode", "carry")}
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        expert.reset()
        for t in range(episode_length):
            action = env.clip_action(expert.act(env))  # as the demonstrations store it
            for key, value in (
                ("noisy", obs["agent_pos"]),
                ("clean", env.noise_free_state()),
                ("action", action),
                ("step", t),
                ("episode", seed),
                ("carry", t < env.reference.n_carry),
            ):
                rows[key].append(value)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
    env.close()
    return {k: np.asarray(v) for k, v in rows.items()}


def stack_history(x: np.ndarray, episode: np.ndarray, n_obs: int) -> np.ndarray:
    """(N, n_obs * D): the last `n_obs` rows of `x` within each episode, oldest first, the first row repeated
    before the episode starts."""
    starts = np.r_[0, np.flatnonzero(np.diff(episode)) + 1]
    first = starts[np.searchsorted(starts, np.arange(len(x)), side="right") - 1]
    idx = np.maximum(np.arange(len(x))[:, None] - np.arange(n_obs)[None, ::-1], first[:, None])
    return x[idx].reshape(len(x), -1)


def ridge_fit(x: np.ndarray, y: np.ndarray, ridge: float) -> np.ndarray:
    """Weights of y ~ [x, 1] with an L2 penalty `ridge` x n on every weight."""
    xb = np.c_[x, np.ones(len(x))]
    return np.linalg.solve(xb.T @ xb + ridge * len(x) * np.eye(xb.shape[1]), xb.T @ y)


def ridge_predict(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.c_[x, np.ones(len(x))] @ w


def step_features(step: np.ndarray) -> np.ndarray:
    """A piecewise-linear basis of the step index (knots every 25 steps), so the fit can follow the clock."""
    return np.stack([np.minimum(step, k) / 100.0 for k in range(25, 201, 25)] + [step / 100.0], axis=1)


def evaluate(data: dict[str, np.ndarray], histories: list[int], test_episodes: int, ridge: float) -> list[dict]:
    """One row per (source, H_o, phase): held-out mean |error| of dp per axis (mm) and of the 6D part."""
    test = data["episode"] >= data["episode"].max() + 1 - test_episodes
    rows = []
    for n_obs in histories:
        noisy = stack_history(data["noisy"].astype(np.float64), data["episode"], n_obs)
        clean = stack_history(data["clean"].astype(np.float64), data["episode"], n_obs)
        inputs = {
            "noisy": noisy,
            "noise-free": clean,
            "noise-free + step": np.c_[clean, step_features(data["step"])],
        }
        for source in SOURCES:
            for phase, in_phase in (("carry", data["carry"]), ("insertion", ~data["carry"])):
                train_rows, test_rows = in_phase & ~test, in_phase & test
                if not train_rows.any() or not test_rows.any():
                    continue  # e.g. episodes cut before the descent
                w = ridge_fit(inputs[source][train_rows], data["action"][train_rows], ridge)
                err = np.abs(data["action"][test_rows] - ridge_predict(w, inputs[source][test_rows]))
                dp_err = 1000.0 * err[:, DP].reshape(-1, 2, 3).mean(axis=(0, 1))
                rows.append(
                    {
                        "source": source,
                        "n_obs_steps": n_obs,
                        "phase": phase,
                        "test_frames": int(test_rows.sum()),
                        "dp_abs_err_mm_xyz": [round(float(v), 3) for v in dp_err],
                        "dp_abs_mm": round(float(1000.0 * np.abs(data["action"][test_rows][:, DP]).mean()), 3),
                        "rot6d_abs_err": round(float(np.delete(err, DP, axis=1).mean()), 5),
                    }
                )
    return rows


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--noise", default="low", choices=NOISES)
    p.add_argument("--episodes", type=int, default=100, help="expert episodes recorded (seeds 0, 1, ...)")
    p.add_argument("--test-episodes", type=int, default=10, help="the last episodes, held out of the fit")
    p.add_argument("--histories", type=int, nargs="+", default=[1, 4, 16, 32], help="H_o values to fit")
    p.add_argument("--ridge", type=float, default=1e-3, help="L2 penalty per sample")
    p.add_argument("--episode-length", type=int, default=EPISODE_LENGTH)
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if not 0 < args.test_episodes < args.episodes:
        raise SystemExit(f"--test-episodes ({args.test_episodes}) must be between 1 and --episodes - 1")
    t0 = time.perf_counter()
    data = record(args.noise, args.episodes, args.episode_length)
    logger.info(
        "Recorded %d expert frames (noise %s) in %.1f s", len(data["step"]), args.noise, time.perf_counter() - t0
    )
    rows = evaluate(data, args.histories, args.test_episodes, args.ridge)
    result = {
        "benchmark": "insertion_predictability",
        "command": ["python", "benchmarks/insertion_predictability.py", *(argv if argv is not None else sys.argv[1:])],
        "noise": args.noise,
        "episodes": args.episodes,
        "test_episodes": args.test_episodes,
        "ridge": args.ridge,
        "frames": len(data["step"]),
        "rows": rows,
        "machine": machine_info("cpu"),
        "git": git_info(),
        "seconds": round(time.perf_counter() - t0, 1),
    }
    path = args.out / "insertion" / f"predictability_{args.noise}.json"
    write_json_atomic(path, result)
    logger.info("Wrote %s", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
