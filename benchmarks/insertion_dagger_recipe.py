"""The DAgger recipe for the bimanual insertion task (issue 14): rounds of train -> roll out -> expert labels,
one training seed per call, resumable (a round whose result exists is skipped).

Round 0 trains TC-FMP P1 on the expert demonstrations (`insertion_comparison.py`). Round k >= 1 rolls round
k-1's checkpoint at `--rollout-step` out on 100 seeds starting at 300000 + 10000 x seed + 1000 x (k - 1)
(disjoint from the demonstrations' 0... and the evaluation's 100000...), has the scripted expert label every
visited state (`insertion_dagger.py`), merges those frames after round k-1's training set and trains again,
from scratch, with the same flags and seed. The checkpoint to roll out is a fixed step, not the best one
on the evaluation seeds, so no evaluation result steers the data.

    python benchmarks/insertion_dagger_recipe.py --noise low --seed 0             # the recipe: rounds 0-2
    python benchmarks/insertion_dagger_recipe.py --noise low --seed 0 --rounds 2 --name clip_h16_24_4_t0 \
        --rollout-step 12000 --horizons 16 24 4 --noise-temperature 0           # the first trials' recipe

Results: `<out>/recipe_insertion/dagger<k>_<name>/insertion/<noise>/tcfmp_p1/seed<S>_*.json` (round k's
training, every checkpoint evaluated), `<out>/insertion/dagger/<name>_seed<S>_r<k>.json` (round k's data);
the merged data in `<data-root>/insertion_<noise>_dagger/<name>_seed<S>_r<k>`. Flags this script does not
know go to every `insertion_comparison.py` call unchanged (the recipe, by default: `--horizons 16 24 4
--noise-temperature 0 --ema-decay 0.999 --steps 8000 --checkpoints 4`, the name `clip_h16_24_4_t0_ema999_8k`,
each round's last checkpoint rolled out, 2 rounds; with other flags give `--name` too). Why these: see
docs/bimanual_insertion.md ("Recipe status and diagnostics").
"""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
from pathlib import Path

logger = logging.getLogger("insertion_dagger_recipe")

BENCH = Path(__file__).resolve().parent
REPO_ROOT = BENCH.parent
METHOD = "tcfmp_p1"
DEFAULT_NAME = "clip_h16_24_4_t0_ema999_8k"
DEFAULT_RECIPE = ["--horizons", "16", "24", "4", "--noise-temperature", "0", "--ema-decay", "0.999", "--steps", "8000",
                  "--checkpoints", "4"]  # fmt: skip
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
        help="checkpoint step rolled out for the next round, or 'last' (the default)",
    )
    p.add_argument("--rollout-episodes", type=int, default=100, help="rollouts per round (default 100)")
    p.add_argument("--rollout-max-steps", type=int, default=None, help="episode limit of the rollouts (the env's)")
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


def rollout_checkpoint(run: dict, step: str) -> Path:
    """The pretrained_model folder of `run` at `step` ('last' or a step number), which must still exist."""
    checkpoints = {c["step"]: Path(c["path"]) for c in run["checkpoints"]}
    want = max(checkpoints) if step == "last" else int(step)
    if want not in checkpoints:
        raise SystemExit(f"--rollout-step {step}: {run['_path']} has checkpoints {sorted(checkpoints)}")
    path = checkpoints[want]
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
                cmd = [sys.executable, str(BENCH / "insertion_dagger.py"), "--checkpoint", str(ckpt),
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
