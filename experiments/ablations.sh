#!/usr/bin/env bash
# PushT recipe ablations (state, CPU): one change at a time from the default main job
# (configs/pusht_state_cpu.json), each recipe x training seeds, one `benchmarks/main_job.py` run each
# (about 33 min for the default on 2 cores). Resumable: main_job.py skips a recipe/seed whose result
# file exists. Then writes the report. Run it from a queue: never beside another torch job.
#
#   bash experiments/ablations.sh                                # every recipe below, seeds 0 1 2
#   RECIPES="ema w64_12k" SEEDS="0" bash experiments/ablations.sh
#
# Environment: RECIPES (names below), SEEDS ("0 1 2"), OUT (benchmarks/results/recipe), PYTHON, FBC_DATA (the
# filtered BC dataset of recipe fbc, made by the filtered-BC probe `benchmarks/filtered_bc.py` of commit d794f7a,
# removed since: its finding is in docs/experiments/).
set -euo pipefail
cd "$(dirname "$0")/.."

# The default before `config` (widths 32/64/128, batch 64, 20 000 steps, lr 1e-3): the base of the older recipes,
# so that each still runs what its result files recorded.
W32="--policy.down_dims=[32,64,128] --batch_size=64 --steps=20000 --save_freq=5000 --policy.optimizer_lr=1e-3"
# Filtered BC data (recipe fbc): the human demonstrations + the `config` seed-0 run's own successful episodes.
FBC_DATA=${FBC_DATA:-$PWD/outputs/filtered_bc/config_seed0/data}
declare -A FLAGS=(
  [config]=""                                                           # configs/pusht_state_cpu.json as committed
  [fbc]="--dataset.root=$FBC_DATA --dataset.repo_id=local/pusht_fbc"   # config on the filtered BC data
  [drop0]="$W32"                                                        # the default before w64_b128 (drop_n_last_frames 0)
  [w32_20k]="$W32 --policy.drop_n_last_frames=7"                        # the default before drop0
  [ema]="$W32 --policy.use_ema=true --policy.ema_decay=0.999"
  [lr3e-4]="$W32 --policy.optimizer_lr=3e-4"
  [b128]="$W32 --batch_size=128 --steps=10000 --policy.optimizer_lr=1.4e-3"  # same samples, lr x sqrt(2)
  [w64_b128]="--policy.down_dims=[64,128,256] --batch_size=128 --steps=10000 --save_freq=2500 --policy.optimizer_lr=1.4e-3"  # = config, as flags; 708 samples/s: ~32 min
  [b128_20k]="$W32 --batch_size=128 --policy.optimizer_lr=1.4e-3"      # twice the samples, lr x sqrt(2): ~28 min
  [w64_12k]="$W32 --policy.down_dims=[64,128,256] --steps=12000"        # matched wall time (525 vs 900 samples/s)
  [steps10k]="$W32 --steps=10000"
  [steps30k]="$W32 --steps=30000 --policy.drop_n_last_frames=7"        # run from the w32_20k default
  [h32_a16]="$W32 --policy.horizon=32 --policy.n_action_steps=16 --policy.drop_n_last_frames=15"
  [demos90]="$W32 --dataset.episodes=[$(seq -s, 0 89)]"                  # the Diffusion Policy paper's 90
  [heldout10]="$W32 --dataset.eval_split=0.1 --eval_steps=1000"         # diagnostic: last 10 % of episodes held out
)
RECIPES=${RECIPES:-"config drop0 w32_20k ema lr3e-4 b128 b128_20k w64_b128 w64_12k steps10k steps30k h32_a16 demos90 heldout10"}
SEEDS=${SEEDS:-"0 1 2"}
OUT=${OUT:-benchmarks/results/recipe}
PYTHON=${PYTHON:-python}

for seed in $SEEDS; do
  for recipe in $RECIPES; do
    if [ -z "${FLAGS[$recipe]+set}" ]; then
      echo "unknown recipe '$recipe'; known: ${!FLAGS[*]}" >&2; exit 2
    fi
    if [ "$recipe" = fbc ] && [ ! -f "$FBC_DATA/meta/info.json" ]; then
      echo "recipe fbc needs its data in $FBC_DATA (set FBC_DATA): benchmarks/filtered_bc.py of commit d794f7a" \
        "made it (git show d794f7a:benchmarks/filtered_bc.py)" >&2; exit 2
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
