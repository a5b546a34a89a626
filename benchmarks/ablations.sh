#!/usr/bin/env bash
# PushT recipe ablations (state, CPU): one change at a time from the default main job
# (configs/pusht_state_cpu.json), each recipe x training seeds, one `benchmarks/main_job.py` run each
# (about 28 min for the default on 2 cores). Resumable: main_job.py skips a recipe/seed whose result
# file exists. Then writes the report. Run it from a queue: never beside another torch job.
#
#   bash benchmarks/ablations.sh                                # every recipe below, seeds 0 1 2
#   RECIPES="ema w64_12k" SEEDS="0" bash benchmarks/ablations.sh
#
# Environment: RECIPES (names below), SEEDS ("0 1 2"), OUT (benchmarks/results/recipe), PYTHON.
set -euo pipefail
cd "$(dirname "$0")/.."

declare -A FLAGS=(
  [drop0]=""                                                            # the default (drop_n_last_frames 0)
  [w32_20k]="--policy.drop_n_last_frames=7"                             # the default before drop0
  [ema]="--policy.use_ema=true --policy.ema_decay=0.999"
  [lr3e-4]="--policy.optimizer_lr=3e-4"
  [b128]="--batch_size=128 --steps=10000 --policy.optimizer_lr=1.4e-3"  # same samples, lr x sqrt(2)
  [w64_b128]="--policy.down_dims=[64,128,256] --batch_size=128 --steps=10000 --save_freq=2500 --policy.optimizer_lr=1.4e-3"  # 708 samples/s: ~30 min
  [b128_20k]="--batch_size=128 --policy.optimizer_lr=1.4e-3"           # twice the samples, lr x sqrt(2): ~28 min
  [w64_12k]="--policy.down_dims=[64,128,256] --steps=12000"             # matched wall time (525 vs 900 samples/s)
  [steps10k]="--steps=10000"
  [steps30k]="--steps=30000 --policy.drop_n_last_frames=7"             # run from the w32_20k default
  [h32_a16]="--policy.horizon=32 --policy.n_action_steps=16 --policy.drop_n_last_frames=15"
  [demos90]="--dataset.episodes=[$(seq -s, 0 89)]"                       # the Diffusion Policy paper's 90
  [heldout10]="--dataset.eval_split=0.1 --eval_steps=1000"              # diagnostic: last 10 % of episodes held out
)
RECIPES=${RECIPES:-"drop0 w32_20k ema lr3e-4 b128 b128_20k w64_b128 w64_12k steps10k steps30k h32_a16 demos90 heldout10"}
SEEDS=${SEEDS:-"0 1 2"}
OUT=${OUT:-benchmarks/results/recipe}
PYTHON=${PYTHON:-python}

for seed in $SEEDS; do
  for recipe in $RECIPES; do
    if [ -z "${FLAGS[$recipe]+set}" ]; then
      echo "unknown recipe '$recipe'; known: ${!FLAGS[*]}" >&2; exit 2
    fi
    echo "[ablations] $(date -u +%FT%TZ) $recipe seed $seed: ${FLAGS[$recipe]:-(default)}" >&2
    "$PYTHON" benchmarks/main_job.py --recipe "$recipe" --seed "$seed" --train-flags="${FLAGS[$recipe]}" \
      --out "$OUT" --curve
  done
done
# The held-out run's loss curve (tcfmp-train's loss_curve.json) goes to the report's heldout/ folder.
for seed in $SEEDS; do
  curve=outputs/pusht_main_state_heldout10_seed$seed/train/loss_curve.json
  if [[ " $RECIPES " == *" heldout10 "* && -f $curve && ! -f $OUT/heldout/seed$seed.json ]]; then
    mkdir -p "$OUT/heldout" && cp "$curve" "$OUT/heldout/seed$seed.json"
  fi
done
"$PYTHON" benchmarks/report.py
