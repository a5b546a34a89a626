"""The DAgger recipe for the bimanual insertion task (issue 14): rounds of train -> roll out -> expert labels,
one training seed per call, resumable (a round whose result exists is skipped).

Round 0 trains TC-FMP P1 on the expert demonstrations (`insertion_comparison.py`). Round k >= 1 rolls round
k-1's checkpoint at `--rollout-step` out on 100 seeds starting at 300000 + 10000 x seed + 1000 x (k - 1)
(disjoint from the demonstrations' 0... and the evaluation's 100000...), has the scripted expert label every
visited state (`insertion_dagger.py`), merges those frames after round k-1's training set and trains again,
from scratch, with the same flags and seed. After the last round its chosen checkpoint is rolled out on the
test seeds 100000-100099 (`insertion_failures.py`, `--final-episodes`). Which checkpoint (`--rollout-step`):
the last, a fixed step, or `best`, the highest success in the round's own evaluation, allowed only when that
evaluation ran on validation seeds (`--eval-start-seed 200000`), so no test result steers the data or the
choice (`checkpoint_selection.py`, beside this script).

    python experiments/insertion_dagger_recipe.py --noise low --seed 0             # the recipe: rounds 0-2
    python experiments/insertion_dagger_recipe.py --noise low --seed 0 --name clip_h16_24_4_t0_ema999_8k_val \
        --rollout-step best --eval-start-seed 200000 --horizons 16 24 4 --noise-temperature 0 \
        --ema-decay 0.999 --steps 8000 --checkpoints 4                            # chosen on validation seeds
    python experiments/insertion_dagger_recipe.py --noise low --seed 0 --rounds 2 --name clip_h16_24_4_t0 \
        --rollout-step 12000 --horizons 16 24 4 --noise-temperature 0           # the first trials' recipe

Results: `<out>/recipe_insertion/dagger<k>_<name>/insertion/<noise>/tcfmp_p1/seed<S>_*.json` (round k's
training, every checkpoint evaluated), `<out>/insertion/dagger/<name>_seed<S>_r<k>.json` (round k's data);
the merged data in `<data-root>/insertion_<noise>_dagger/<name>_seed<S>_r<k>`; the final rollouts in
`<out>/insertion/failures/dagger<K>_<name>_seed<S>_final.json`. Flags this script does not
know go to every `insertion_comparison.py` call unchanged (the recipe, by default: `--horizons 16 24 4
--noise-temperature 0 --ema-decay 0.999 --steps 8000 --checkpoints 2 --episode-clock`, the name
`clip_h16_24_4_t0_ema999_8k_clock`, each round's last checkpoint rolled out, 2 rounds; with other flags give
`--name` too; the recipe before the episode clock: `--name clip_h16_24_4_t0_ema999_8k --horizons 16 24 4
--noise-temperature 0 --ema-decay 0.999 --steps 8000 --checkpoints 4`). Why these: see
docs/bimanual_insertion.md ("Recipe status and diagnostics").
"""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
from pathlib import Path

from checkpoint_selection import TEST_EPISODES, VALIDATION_START_SEED, select_checkpoint

from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED

logger = logging.getLogger("insertion_dagger_recipe")

HERE = Path(__file__).resolve().parent  # experiments/
REPO_ROOT = HERE.parent
BENCH = REPO_ROOT / "benchmarks"
METHOD = "tcfmp_p1"
DEFAULT_NAME = "clip_h16_24_4_t0_ema999_8k_clock"
DEFAULT_RECIPE = ["--horizons", "16", "24", "4", "--noise-temperature", "0", "--ema-decay", "0.999", "--steps", "8000",
                  "--checkpoints", "2", "--episode-clock"]  # fmt: skip
ROLLOUT_SEED_BASE, SEED_STRIDE, ROUND_STRIDE = 300_000, 10_000, 1_000


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--noise", required=True, choices=["none", "low", "high"])
    p.add_argument("--seed", required=True, type=int, help="training seed of every round")
    p.add_argument("--rounds", type=int, default=2, help="DAgger rounds after round 0 (default 2)")
    p.add_argument("--name", default=None, help=f"recipe name in the result folders (default {DEFAULT_NAME})")
    p.add_argument(
        "--rollout-step",
        default="last",
        help="which checkpoint of a round is rolled out for the next round and, after the last round, on the test "
        "seeds: 'last' (the default), 'best' (the highest success in the round's own evaluation, which must then "
        f"be on validation seeds: give --eval-start-seed {VALIDATION_START_SEED}) or a step number",
    )
    p.add_argument("--rollout-episodes", type=int, default=100, help="rollouts per round (default 100)")
    p.add_argument(
        "--final-episodes",
        type=int,
        default=TEST_EPISODES,
        help=f"the last round's chosen checkpoint rolled out on the test seeds {EVAL_START_SEED}... by "
        f"insertion_failures.py (default {TEST_EPISODES}; 0: skip)",
    )
    p.add_argument(
        "--rollout-max-steps", type=int, default=None, help="episode limit of the rollouts, final ones too (the env's)"
    )
    p.add_argument("--rollout-batch-size", type=int, default=10, help="envs stepped together in the rollouts")
    p.add_argument("--data-root", type=Path, default=REPO_ROOT / "outputs/bench_data")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    return p


def rollout_start_seed(seed: int, round_k: int) -> int:
    """First rollout seed of round `round_k` (>= 1) for training seed `seed`: 1000 seeds per round, 10 rounds per
    training seed, from 300000 on."""
    if round_k < 1 or seed < 0 or round_k > SEED_STRIDE // ROUND_STRIDE:
        raise ValueError(f"round {round_k} of seed {seed}: rounds are 1..{SEED_STRIDE // ROUND_STRIDE}, seeds >= 0")
    return ROLLOUT_SEED_BASE + SEED_STRIDE * seed + ROUND_STRIDE * (round_k - 1)


def finished_run(folder: Path, noise: str, seed: int) -> dict | None:
    """The newest complete result of `seed` in a recipe folder, or None."""
    runs = []
    for path in (folder / "insertion" / noise / METHOD).glob(f"seed{seed}_*.json"):
        if path.name.endswith(".partial.json"):
            continue
        r = json.loads(path.read_text())
        if r.get("complete"):
            runs.append((r["created_utc"], path, r))
    if not runs:
        return None
    _, path, run = max(runs)
    return {**run, "_path": str(path)}


def rollout_checkpoint(run: dict, rule: str) -> Path:
    """The pretrained_model folder of `run`'s checkpoint that `rule` picks ('last', 'best' or a step number;
    `checkpoint_selection.select_checkpoint`), which must still exist."""
    try:
        chosen = select_checkpoint(run, rule)
    except ValueError as err:
        raise SystemExit(f"--rollout-step {rule}, {run['_path']}: {err}") from None
    path = Path(chosen["path"])
    logger.info("Checkpoint '%s' of %s: step %d (%.0f %% success)", rule, run["_path"], chosen["step"],
                chosen["pc_success"])  # fmt: skip
    if not (path / "config.json").is_file():
        raise SystemExit(
            f"checkpoint {path} of {run['_path']} is gone, so its DAgger round cannot be collected: "
            f"move that result file away to train the round again"
        )
    return path


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    args, recipe = build_parser().parse_known_args(sys.argv[1:] if argv is None else argv)
    if recipe and args.name is None:
        raise SystemExit(f"recipe flags {' '.join(recipe)} given: name the recipe with --name")
    name, recipe = args.name or DEFAULT_NAME, recipe or DEFAULT_RECIPE
    if "--train-data" in recipe or "--method" in recipe:
        raise SystemExit("--train-data and --method are this script's to set (TC-FMP P1, each round's data)")
    if args.rollout_step == "best" and not any(t.startswith("--eval-start-seed") for t in recipe):
        raise SystemExit(
            "--rollout-step best chooses each round's checkpoint by its own evaluation, which by default runs on "
            f"the test seeds {EVAL_START_SEED}...: add --eval-start-seed {VALIDATION_START_SEED} (validation seeds)"
        )
    common = ["--method", METHOD, "--noise", args.noise, "--seed", str(args.seed), "--data-root", str(args.data_root)]
    train_data, previous = None, None  # this round's training set (None: the demonstrations); round k-1's result
    for k in range(args.rounds + 1):
        folder = args.out / "recipe_insertion" / f"dagger{k}_{name}"
        if k > 0:
            tag = f"{name}_seed{args.seed}_r{k}"
            root = args.data_root / f"insertion_{args.noise}_dagger" / tag
            summary = args.out / "insertion" / "dagger" / f"{tag}.json"
            if not (summary.is_file() and (root / "meta/info.json").is_file()):
                ckpt = rollout_checkpoint(previous, args.rollout_step)
                cmd = [sys.executable, str(HERE / "insertion_dagger.py"), "--checkpoint", str(ckpt),
                       "--demos", previous["data"]["dataset_root"], "--noise", args.noise, "--root", str(root),
                       "--summary", str(summary), "--episodes", str(args.rollout_episodes),
                       "--start-seed", str(rollout_start_seed(args.seed, k)),
                       "--batch-size", str(args.rollout_batch_size)]  # fmt: skip
                cmd += [] if args.rollout_max_steps is None else ["--max-steps", str(args.rollout_max_steps)]
                logger.info("Round %d: collecting %s", k, " ".join(cmd))
                subprocess.run(cmd, check=True)
            train_data = root
        previous = finished_run(folder, args.noise, args.seed)
        if previous is not None:
            logger.info("Round %d: %s exists, skipped", k, previous["_path"])
            continue
        cmd = [sys.executable, str(BENCH / "insertion_comparison.py"), *common, "--out", str(folder), *recipe]
        cmd += [] if train_data is None else ["--train-data", str(train_data)]
        logger.info("Round %d: training %s", k, " ".join(cmd))
        subprocess.run(cmd, check=True)
        previous = finished_run(folder, args.noise, args.seed)
        if previous is None:
            raise SystemExit(f"round {k}: insertion_comparison.py finished without a complete result in {folder}")
    if args.final_episodes > 0:
        final_rollouts(args, name, previous)
    return 0


def final_rollouts(args: argparse.Namespace, name: str, last_round: dict) -> Path:
    """The last round's chosen checkpoint rolled out on the test seeds (`insertion_failures.py`, the file
    `<out>/insertion/failures/dagger<K>_<name>_seed<S>_final.json` that the report's seed summary reads);
    skipped when that file exists."""
    path = args.out / "insertion" / "failures" / f"dagger{args.rounds}_{name}_seed{args.seed}_final.json"
    if path.is_file():
        logger.info("Final rollouts: %s exists, skipped", path)
        return path
    ckpt = rollout_checkpoint(last_round, args.rollout_step)
    cmd = [sys.executable, str(HERE / "insertion_failures.py"), "--checkpoint", str(ckpt), "--name", path.stem,
           "--noise", args.noise, "--episodes", str(args.final_episodes), "--out", str(args.out)]  # fmt: skip
    cmd += [] if args.rollout_max_steps is None else ["--episode-length", str(args.rollout_max_steps)]
    logger.info("Final rollouts on the test seeds: %s", " ".join(cmd))
    subprocess.run(cmd, check=True)
    return path


if __name__ == "__main__":
    raise SystemExit(main())
