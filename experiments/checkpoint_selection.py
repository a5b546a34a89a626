"""Which checkpoint of a finished benchmark run to roll out or report: the last one, a fixed step, or the best
one on validation seeds.

Why a rule at all (issue 14): the insertion recipe's last checkpoint is not a stable choice. Seed 2 of its
second DAgger round reached 62 % at 4k steps and 8 % at 8k (100 episodes each), while seeds 0 and 1 rose to
their last checkpoint. A checkpoint chosen by its success on the seeds it is then reported on is biased upward,
so `best` refuses a run whose checkpoints were evaluated on the test seeds: evaluate them on validation seeds
(`insertion_comparison.py --eval-start-seed 200000`) and report the chosen one on the test seeds.
"""

from __future__ import annotations

from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED

TEST_EPISODES = 100  # a recipe's final rollouts: seeds EVAL_START_SEED .. EVAL_START_SEED + 99
VALIDATION_START_SEED = 200_000  # per-checkpoint evaluation seeds that a selection may use
RULES = ("last", "best")


def reported_seeds() -> range:
    """The test seeds: those a recipe's final checkpoint is reported on (every benchmark's evaluation seeds)."""
    return range(EVAL_START_SEED, EVAL_START_SEED + TEST_EPISODES)


def evaluated_seeds(run: dict) -> set[int]:
    """Every seed any checkpoint of `run` was rolled out on (the run's `eval.seeds` and each checkpoint's)."""
    seeds = set((run.get("eval") or {}).get("seeds") or [])
    for c in run["checkpoints"]:
        seeds.update(c.get("seeds") or [])
    return seeds


def select_checkpoint(run: dict, rule: str) -> dict:
    """The checkpoint record of `run` (a benchmark result whose `checkpoints` carry `step`, `pc_success` and
    `avg_sum_reward`) that `rule` picks: 'last'; 'best' (the highest success, then the higher mean return, then
    the later step), only on a run evaluated on validation seeds; or a step number. ValueError otherwise."""
    checkpoints = run.get("checkpoints") or []
    if not checkpoints:
        raise ValueError("the run has no evaluated checkpoints to choose from")
    if rule == "last":
        return max(checkpoints, key=lambda c: c["step"])
    if rule == "best":
        on_test = evaluated_seeds(run) & set(reported_seeds())
        if on_test:
            raise ValueError(
                f"'best' would choose the checkpoint by its success on the test seeds ({min(on_test)}...), the "
                f"seeds it is then reported on: evaluate the run's checkpoints on validation seeds instead "
                f"(insertion_comparison.py --eval-start-seed {VALIDATION_START_SEED}), or use 'last' or a step"
            )
        return max(checkpoints, key=lambda c: (c["pc_success"], c.get("avg_sum_reward", 0.0), c["step"]))
    try:
        step = int(rule)
    except ValueError:
        raise ValueError(f"checkpoint rule {rule!r}: use one of {', '.join(RULES)} or a step number") from None
    by_step = {c["step"]: c for c in checkpoints}
    if step not in by_step:
        raise ValueError(f"step {step}: the run has checkpoints at {sorted(by_step)}")
    return by_step[step]
