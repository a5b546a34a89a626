"""Where a trained policy's insertion episodes end: every episode's last state classified from the simulator's
true state, rolled out through LeRobot's eval code on the Table II evaluation seeds (100000, ...). The insertion
DAgger recipe (`insertion_dagger_recipe.py`) rolls its final checkpoint out with it.

    python experiments/insertion_failures.py --checkpoint outputs/bench_runs/.../020000/pretrained_model \\
        --name dagger0_seed1_20k [--noise low] [--episodes 100] [--override n_action_steps=1]
    python experiments/insertion_failures.py --checkpoint expert --name expert   # the scripted expert, for reference

Writes `<out>/insertion/failures/<name>.json` (per-episode traces and the summary).
Where a policy's insertion episodes end: a per-episode trace of the true peg-hole errors and a
classification of every episode's last state.

The success rule (`task.is_seated`) says only whether both far pegs are seated. To tell which part of the
task a policy fails at, `InsertionTraceRecorder` records, from the simulator's true state (not the noisy
observation), each step's largest far-peg xy error and the height of the higher hole above its seat, plus
how far each gripper has slid on the adapter since the reset (`slip_mm`, for information: the scripted
expert's own grippers slide too, a median of 30 mm and at most 73 mm by the end of its 100 episodes at noise
low, `experiments/insertion_failures.py --checkpoint expert`, so a slide is no failure in itself; one past
`LOST_GRASP_MM` is counted as a lost grasp, and the per-step `slip_trace_mm` says when it happened). `classify`
then names the end state:

- `success`: seated (the env terminated with `is_success`).
- `physics failure`: the env ended the episode on a MuJoCo warning or a non-finite state.
- `away from the pegs`: the episode ended with a far peg more than `NEAR_PEGS_M` off its hole in xy.
- `above the pegs`: near in xy but the holes still above the peg tips (the expert waits there, 4 mm above
  the tips, until the xy error is inside its 3 mm capture range).
- `on the pegs, not seated`: the holes are below the peg tips but not within the seated tolerance (jammed,
  tilted, or still going down when the episode ran out).
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL, registers the gym id and the env type)
from lerobot_tcfmp.benchmarking.insertion import checkpoint_obs_type
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH
from lerobot_tcfmp.envs.bimanual_insertion.noise import NOISE_LEVELS
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED
from lerobot_tcfmp.rollout.recorder import SeededEpisodeRecorder, record_rollouts

AVERAGED_FROM_FILE = "averaged_from.json"  # what an averaged checkpoint folder records about its sources

NEAR_PEGS_M = 0.01
# A grasp slide past this is labelled a lost grasp: 2.7 x the expert's largest end-of-episode slide at noise low
# (73 mm over 100 episodes). A label, not a proven cause of failure: 12 successful episodes of the committed
# DAgger-policy files end with more (at most 321 mm).
LOST_GRASP_MM = 200.0
CLASSES = (
    "success",
    "physics failure",
    "away from the pegs",
    "above the pegs",
    "on the pegs, not seated",
)


def _grasp_offsets(env) -> np.ndarray:
    """(A, 3) each gripper's position in the dynamic adapter's frame."""
    a_pos, a_rot = env.adapter_pose()
    return np.stack([a_rot.T @ (env.robot.ee_pose(arm)[0] - a_pos) for arm in env.arms])


def step_errors(env) -> tuple[float, float]:
    """(largest far-peg xy error, height of the higher far hole above its seat), metres, true state."""
    err = env.peg_errors()
    return float(np.max(np.linalg.norm(err[:, :2], axis=1))), float(np.max(-err[:, 2]))


def classify(success: bool, failure: str | None, xy_m: float, height_m: float) -> str:
    """The class (one of `CLASSES`) of an episode that ended with these numbers (see the module doc)."""
    from lerobot_tcfmp.envs.bimanual_insertion import geometry as g

    if success:
        return "success"
    if failure:
        return "physics failure"
    if xy_m > NEAR_PEGS_M:
        return "away from the pegs"
    if height_m >= g.PEG_HEIGHT:
        return "above the pegs"
    return "on the pegs, not seated"


class InsertionTraceRecorder(SeededEpisodeRecorder):
    """Per seeded episode: `xy_mm`, `height_mm` (one entry per step, see `step_errors`), `slip_trace_mm` (one
    entry per step: the larger of the two grippers' slides from their grasp at the reset), `slip_mm` (that
    slide at the end), `success` and `failure`;
    `summarize` adds `end` (the `classify` class)."""

    def start_episode(self, rec: dict, obs, info: dict) -> None:
        env = self.env.unwrapped
        rec.update(xy_mm=[], height_mm=[], slip_trace_mm=[], success=False, failure=None, _grasp=_grasp_offsets(env))

    def record_step(self, rec: dict, action, obs, reward: float, info: dict) -> None:
        env = self.env.unwrapped
        xy, height = step_errors(env)
        rec["xy_mm"].append(round(1000 * xy, 2))
        rec["height_mm"].append(round(1000 * height, 2))
        rec["success"] = rec["success"] or bool(info.get("is_success", False))
        rec["failure"] = rec["failure"] or info.get("failure_reason")
        slip = float(np.max(np.linalg.norm(_grasp_offsets(env) - rec["_grasp"], axis=1)))
        rec["slip_mm"] = round(1000 * slip, 2)
        rec["slip_trace_mm"].append(rec["slip_mm"])


def _lost_before_near(episode: dict, near_mm: float) -> bool:
    """Whether the grasp slide first passed `LOST_GRASP_MM` before the xy error first came within `near_mm`."""
    n = len(episode["xy_mm"])
    lost_at = next(i for i, v in enumerate(episode["slip_trace_mm"]) if v > LOST_GRASP_MM)
    near_at = next((i for i, v in enumerate(episode["xy_mm"]) if v < near_mm), n)
    return lost_at < near_at


def summarize(episodes: list[dict], capture_mm: float = 3.0, near_mm: float = 30.0) -> dict:
    """(Re)sets each episode's `end` (`classify` of its last step, so files written by an older classification
    are summarised by this one) and returns the counts per class, for the failures the median end xy error,
    how many were ever inside the expert's capture range (`capture_mm`) and how many never came within
    `near_mm` in xy (the carry never brought the holes over the pegs), the median grasp slide of
    successes and failures, how many failures lost the grasp (a slide past `LOST_GRASP_MM`, at any step; at the
    end in files from before `slip_trace_mm`) and, when the episodes have the trace (else None), how many lost
    it before the holes ever came within `near_mm` (in the carry) rather than after (over the pegs)."""
    for e in episodes:
        e["end"] = classify(e["success"], e["failure"], e["xy_mm"][-1] / 1000, e["height_mm"][-1] / 1000)
    counts = {c: sum(e["end"] == c for e in episodes) for c in CLASSES}
    failed = [e for e in episodes if e["end"] != "success"]
    lost = [e for e in failed if max(e.get("slip_trace_mm") or [e["slip_mm"]]) > LOST_GRASP_MM]
    traced = any("slip_trace_mm" in e for e in episodes)
    return {
        "episodes": len(episodes),
        "counts": counts,
        "failed_median_end_xy_mm": float(np.median([e["xy_mm"][-1] for e in failed])) if failed else None,
        "failed_ever_captured": sum(min(e["xy_mm"]) < capture_mm for e in failed),
        "failed_never_near": sum(min(e["xy_mm"]) >= near_mm for e in failed),
        "median_slip_mm": {
            group: float(np.median([e["slip_mm"] for e in eps])) if eps else None
            for group, eps in (("success", [e for e in episodes if e["success"]]), ("failure", failed))
        },
        "failed_lost_grasp": len(lost),
        "lost_grasp_in_carry": sum(_lost_before_near(e, near_mm) for e in lost) if traced else None,
        "median_steps_success": float(np.median([len(e["xy_mm"]) for e in episodes if e["end"] == "success"]))
        if counts["success"]
        else None,
    }


def expert_rollouts(noise: str, n_episodes: int, start_seed: int, max_steps: int) -> list[dict]:
    """The `InsertionTraceRecorder` records of the scripted expert on seeds `start_seed`, ... (the reference
    row: the expert's actions within the per-step limits, as the demonstrations store them)."""
    from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
    from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert

    env = InsertionTraceRecorder(BimanualInsertionEnv(obs_type="state", noise=noise))
    expert = InsertionExpert()
    for seed in range(start_seed, start_seed + n_episodes):
        env.reset(seed=seed)
        expert.reset()
        for _ in range(max_steps):
            if env.step(env.unwrapped.clip_action(expert.act(env)))[2]:
                break
    env.close()
    return [{k: v for k, v in rec.items() if not k.startswith("_")} for rec in env.episodes.values()]


logger = logging.getLogger("insertion_failures")

EXPERT = "expert"  # --checkpoint expert: the scripted expert's episodes, the reference row


def averaged_from(checkpoint: Path) -> list[str] | None:
    """The checkpoints an averaged folder (made by the checkpoint-averaging probe, last present at d794f7a) was
    made from; None otherwise."""
    path = checkpoint / AVERAGED_FROM_FILE
    return json.loads(path.read_text())["checkpoints"] if path.is_file() else None


def parse_override(text: str) -> tuple[str, object]:
    """`field=value`, the value read as JSON where it parses (numbers, true/false, null), else as a string."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--override takes field=value, got {text!r}")
    field, value = text.split("=", 1)
    try:
        return field, json.loads(value)
    except json.JSONDecodeError:
        return field, value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--checkpoint", type=Path, required=True, help=f"a pretrained_model folder, or {EXPERT!r}")
    p.add_argument("--name", required=True, help="result file stem (say which run and step)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--eval-batch-size", type=int, default=10)
    p.add_argument("--episode-length", type=int, default=EPISODE_LENGTH)
    p.add_argument("--instruction", default="P1", help="the env's instruction (P1..P4 or a sentence)")
    p.add_argument(
        "--override", type=parse_override, action="append", default=[], help="policy config field=value (repeat)"
    )
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    p.add_argument("--noise", default="low", choices=list(NOISE_LEVELS))
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    overrides = dict(args.override)
    if str(args.checkpoint) == EXPERT:
        t0 = time.perf_counter()
        episodes = expert_rollouts(args.noise, args.episodes, EVAL_START_SEED, args.episode_length)
        numbers = {
            "pc_success": 100.0 * sum(e["success"] for e in episodes) / len(episodes),
            "eval_ep_s": (time.perf_counter() - t0) / len(episodes),
        }
    else:
        if not (args.checkpoint / "config.json").is_file():
            raise SystemExit(
                f"{args.checkpoint} holds no config.json: pass a checkpoint's pretrained_model folder "
                f"(or '{EXPERT}' for the scripted expert)"
            )
        from lerobot_tcfmp.envs.configs import BimanualInsertionEnvConfig

        env_cfg = BimanualInsertionEnvConfig(
            noise=args.noise,
            obs_type=checkpoint_obs_type(args.checkpoint),
            instruction=args.instruction,
            episode_length=args.episode_length,
        )
        records, numbers = record_rollouts(
            args.checkpoint,
            env_cfg,
            InsertionTraceRecorder,
            n_episodes=args.episodes,
            start_seed=EVAL_START_SEED,
            batch_size=args.eval_batch_size,
            policy_overrides=overrides,
        )
        episodes = [{k: v for k, v in rec.items() if not k.startswith("_")} for rec in records]
    summary = summarize(episodes)
    result = {
        "benchmark": "insertion_failures",
        "command": ["python", "experiments/insertion_failures.py", *(argv if argv is not None else sys.argv[1:])],
        "checkpoint": str(args.checkpoint),
        "noise": args.noise,
        "episodes": args.episodes,
        "start_seed": EVAL_START_SEED,
        "policy_overrides": overrides,
        "averaged_from": averaged_from(args.checkpoint),
        "pc_success": numbers["pc_success"],
        "eval_ep_s": numbers["eval_ep_s"],
        "summary": summary,
        "per_episode": episodes,
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    path = args.out / "insertion" / "failures" / f"{args.name}.json"
    write_json_atomic(path, result)
    logger.info("%s: %s -> %s", args.name, summary["counts"], path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
