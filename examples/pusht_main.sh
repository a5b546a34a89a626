#!/usr/bin/env bash
# The main job: convert the offline PushT demos, train TC-FMP with tcfmp-train (lerobot-train's flags, the data
# held in memory), evaluate it in gym-pusht with lerobot-eval, print success rate and average max reward.
# CPU-sized (state-based) by default.
#
#   bash examples/pusht_main.sh                        # state mode, configs/pusht_state_cpu.json
#   MODE=image bash examples/pusht_main.sh             # image recipe for the CPU, configs/pusht_image_cpu.json
#   MODE=image DEVICE=cuda bash examples/pusht_main.sh # the paper's image recipe (GPU-sized), configs/pusht_image.json
#   STEPS=2000 EPISODES=10 bash examples/pusht_main.sh # a shorter run
#   SEED=1 bash examples/pusht_main.sh                 # another training seed
#
# Environment: OUT (default outputs/pusht_main_<mode>[_seed<SEED>]), STEPS, SEED (training seed, default
# the config's), EPISODES (eval episodes, default 100), EVAL_SEED (first evaluation seed, default 100000, the
# test range; 200000 is the validation range for runs that choose a setting), DEVICE (default cpu),
# PUSHT_ZARR (default: ../shared/data/pusht/pusht_cchi_v7_replay.zarr), DEMOS (convert only the first N
# demonstration episodes; for smoke tests), TRAIN_FLAGS (extra tcfmp-train flags, last so they win, e.g.
# TRAIN_FLAGS="--policy.use_ema=true --steps=12000"), EVAL_ONLY=1 (skip conversion and training:
# evaluate the existing run in OUT again, with the config's current sampler, into OUT/eval_<time>).
set -euo pipefail
cd "$(dirname "$0")/.."
# Use the README's virtual environment when it is not active.
if [ -z "${VIRTUAL_ENV:-}" ] && [ -f .venv/bin/activate ]; then . .venv/bin/activate; fi
export HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1 WANDB_MODE=disabled

START_S=$(date +%s)
MODE=${MODE:-state}
OUT=${OUT:-outputs/pusht_main_${MODE}${SEED:+_seed$SEED}}
EPISODES=${EPISODES:-100}
EVAL_SEED=${EVAL_SEED:-100000}
DEVICE=${DEVICE:-cpu}
ZARR_ARG=()
[ -n "${PUSHT_ZARR:-}" ] && ZARR_ARG=(--zarr "$PUSHT_ZARR")
[ -n "${DEMOS:-}" ] && ZARR_ARG+=(--episodes "$DEMOS")

case "$MODE" in
  state) CONFIG=configs/pusht_state_cpu.json; CONVERT=(--no-images --environment-state)
         OBS_TYPE=environment_state_agent_pos ;;
  image) CONFIG=configs/pusht_image_cpu.json; [ "$DEVICE" = cuda ] && CONFIG=configs/pusht_image.json
         CONVERT=(); OBS_TYPE=pixels_agent_pos ;;  # 96x96 like the data
  *) echo "MODE must be 'state' or 'image', got '$MODE'" >&2; exit 2 ;;
esac
# An image policy whose encoder is supervised by the block's keypoints (`env_state_supervision_weight` > 0, in the
# config or TRAIN_FLAGS) trains on them as a target, never an input: the data then hold them too.
if [ "$MODE" = image ] && python -c 'import json, re, sys
weight = json.load(open(sys.argv[1]))["policy"].get("env_state_supervision_weight", 0)
flags = re.findall(r"--policy\.env_state_supervision_weight[= ]([^ ]+)", sys.argv[2])
sys.exit(0 if float(flags[-1] if flags else weight) > 0 else 1)' "$CONFIG" "${TRAIN_FLAGS:-}"; then
  CONVERT=(--environment-state)
fi
STEPS_ARG=()
[ -n "${STEPS:-}" ] && STEPS_ARG=(--steps="$STEPS" --save_freq="$STEPS")
[ -n "${SEED:-}" ] && STEPS_ARG+=(--seed="$SEED")

DATA="$OUT/data"
EVAL_DIR="$OUT/eval"
if [ -n "${EVAL_ONLY:-}" ]; then
  if [ ! -f "$OUT/train/checkpoints/last/pretrained_model/config.json" ]; then
    echo "EVAL_ONLY=1 needs a finished run in $OUT (no $OUT/train/checkpoints/last)." >&2; exit 2
  fi
  EVAL_DIR="$OUT/eval_$(date -u +%Y%m%dT%H%M%SZ)"
else
# The converter writes into $DATA.partial and renames it on success, so an interrupted conversion never
# leaves a $DATA. An existing $DATA (an older run, other flags) is used only if it is complete: every
# source episode with its frame count, the features of this mode, readable files; else it is rebuilt.
if [ -e "$DATA" ] && ! tcfmp-convert-pusht --verify --root "$DATA" "${CONVERT[@]}" "${ZARR_ARG[@]}"; then
  echo "$DATA is not a complete conversion for MODE=$MODE: rebuilding it." >&2
  rm -rf "$DATA"
fi
if [ ! -e "$DATA" ]; then
  tcfmp-convert-pusht --root "$DATA" "${CONVERT[@]}" "${ZARR_ARG[@]}"
fi

if [ -e "$OUT/train" ]; then
  echo "$OUT/train exists: remove it or set OUT=<new dir> (a run is never overwritten)." >&2; exit 2
fi
# tcfmp-train = lerobot-train (same flags, config and checkpoints) with the dataset held in memory.
tcfmp-train --config_path="$CONFIG" --dataset.root="$(realpath "$DATA")" --output_dir="$OUT/train" \
  --policy.device="$DEVICE" --dataset.video_backend=pyav "${STEPS_ARG[@]}" ${TRAIN_FLAGS:-}
fi

# EVAL_ONLY: the config's current sampler (evaluation-only settings) replaces the one saved with the run.
SAMPLER=""
[ -n "${EVAL_ONLY:-}" ] && SAMPLER=$(python -c 'import json, sys; p = json.load(open(sys.argv[1]))["policy"]
keys = ("solver", "num_inference_steps", "guidance_scale", "n_action_steps", "noise_temperature")
print(" ".join(f"--policy.{k}={p[k]}" for k in keys if k in p))' "$CONFIG")
# The installed LeRobot's flags for gym-pusht (lerobot_tcfmp/compat.py: 0.6.1 and 0.7 differ), 10 envs at a time
# (LeRobot 0.7 without images: all episodes in one batch, as recording needs).
# (`python -c`, not `-m`: the package imports compat first, and runpy would warn about it.)
EVAL_FLAGS=$(python -c 'import sys; from lerobot_tcfmp.compat import main; main(sys.argv[1:])' \
  --eval-flags "$OBS_TYPE" "$EPISODES" 10)
# LeRobot 0.7 records state-only evaluations as datasets (lerobot_tcfmp/compat.py), one `datasets` "Map" bar per
# episode: HF_DATASETS_DISABLE_PROGRESS_BARS=1 hides them, for lerobot-eval only. Not exported for the whole job:
# loading a dataset (tcfmp-train) runs LeRobot's SuppressProgressBars, whose exit re-enables the bars, and with the
# variable set `datasets` answers that with a "Cannot enable progress bars" UserWarning (two per tcfmp-train).
HF_DATASETS_DISABLE_PROGRESS_BARS=1 \
lerobot-eval --policy.path="$OUT/train/checkpoints/last/pretrained_model" --env.type=pusht $EVAL_FLAGS \
  --eval.n_episodes="$EPISODES" --policy.device="$DEVICE" --seed="$EVAL_SEED" --output_dir="$EVAL_DIR" $SAMPLER

python - "$EVAL_DIR/eval_info.json" "$(( $(date +%s) - START_S ))" "${EVAL_ONLY:+evaluation only}" <<'PY'
import json, sys
o = json.load(open(sys.argv[1]))["overall"]
what = "evaluation-only wall time" if sys.argv[3] else "main job wall time"
print(f"TC-FMP on PushT ({o['n_episodes']} episodes): success rate {o['pc_success']:.1f}%, "
      f"average max reward {o['avg_max_reward']:.3f}, {o['eval_ep_s']:.1f} s per episode; "
      f"{what} {int(sys.argv[2]) / 60:.1f} min")
PY
