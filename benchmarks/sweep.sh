#!/usr/bin/env bash
# The comparison sweeps (PushT, Table I; insertion, Table II): 7 methods (TC-FMP P1-P4, FMP, SFP, Diffusion
# Policy) x seeds 0 1 2 [x noise low, high], one benchmarks/pusht_comparison.py (insertion_comparison.py) run
# each. A run whose result file exists (<OUT>/<TASK>/<MODE or noise>/<method>/seed<S>_*.json, not *.partial.json)
# with the sweep's budget (steps, checkpoints, rollouts) and the comparison's protocol
# (benchmarks/comparison_protocol.py) is skipped, so the sweep resumes where it stopped; a run stopped during its
# evaluation (its *.partial.json) is continued with the runner's --resume, no training again; runs with other
# settings stay and are reported in tables of their own. Then writes the report.
#
#   bash benchmarks/sweep.sh
#   STEPS=4000 CHECKPOINTS=10 EPISODES=20 SEEDS="0 1" bash benchmarks/sweep.sh
#
#   TASK=insertion bash benchmarks/sweep.sh      # Table II: the insertion task, NOISES="low high"
#   TASK=insertion METHODS="tcfmp_p1 tcfmp_p4 fmp sfp diffusion" DIFFUSION_INFERENCE_STEPS=10 bash benchmarks/sweep.sh
#                                                 # Table II as BENCHMARKS.md reports it (P2/P3 cut for CPU time)
#
# Environment: TASK (pusht | insertion), STEPS (default: the mode / task config's), CHECKPOINTS (10; insertion 5),
# EPISODES (eval episodes per checkpoint, 50), SEEDS ("0 1 2"), METHODS (all seven), MODE (state; PushT),
# NOISES ("low high"; insertion, result files <OUT>/insertion/<noise>/<method>/), OUT (benchmarks/results),
# BATCH_SIZE (the config's), DIFFUSION_INFERENCE_STEPS (unset: DDPM-100; insertion: Table II's DDIM-10), DEVICE (cpu),
# EXTRA_ARGS (more runner flags, none that the protocol fixes), REPORT (1: run benchmarks/report.py at the end; 0: skip).
set -euo pipefail
cd "$(dirname "$0")/.."
export HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1 WANDB_MODE=disabled

TASK=${TASK:-pusht}
MODE=${MODE:-state}
OUT=${OUT:-benchmarks/results}
SEEDS=${SEEDS:-"0 1 2"}
METHODS=${METHODS:-"tcfmp_p1 tcfmp_p2 tcfmp_p3 tcfmp_p4 fmp sfp diffusion"}
EPISODES=${EPISODES:-50}
PYTHON=${PYTHON:-python}
CHECK_PYTHON=${CHECK_PYTHON:-python3}  # reads result files and the protocol (stdlib only; PYTHON may be a wrapper)
case "$TASK" in
  pusht) RUNNER=benchmarks/pusht_comparison.py; CHECKPOINTS=${CHECKPOINTS:-10}; VARIANTS=$MODE
         case "$MODE" in state) MODE_CONFIG=configs/pusht_state_cpu.json ;; *) MODE_CONFIG=configs/pusht_image.json ;; esac ;;
  insertion) RUNNER=benchmarks/insertion_comparison.py; CHECKPOINTS=${CHECKPOINTS:-5}; VARIANTS=${NOISES:-"low high"}
             MODE_CONFIG=configs/insertion_state_cpu.json
             # Table II's Diffusion Policy sampler unless set (comparison_protocol.TABLE_DIFFUSION_STEPS DDIM steps)
             DIFFUSION_INFERENCE_STEPS=${DIFFUSION_INFERENCE_STEPS:-$(PYTHONPATH=benchmarks "$CHECK_PYTHON" -c \
               'import comparison_protocol as t; print(t.TABLE_DIFFUSION_STEPS)')} ;;
  *) echo "TASK must be pusht or insertion, got $TASK" >&2; exit 2 ;;
esac

ARGS=(--checkpoints "$CHECKPOINTS" --episodes "$EPISODES" --out "$OUT" --resume)
ARGS+=(--device "${DEVICE:-cpu}")
[ -n "${STEPS:-}" ] && ARGS+=(--steps "$STEPS")
[ -n "${BATCH_SIZE:-}" ] && ARGS+=(--batch-size "$BATCH_SIZE")
# shellcheck disable=SC2206
[ -n "${EXTRA_ARGS:-}" ] && ARGS+=($EXTRA_ARGS)
for flag in --lr --horizons --noise-temperature --ema-decay --guidance-scale --episode-clock --train-data \
  --down-dims --eval-start-seed; do
  case " ${EXTRA_ARGS:-} " in *" $flag "* | *" $flag="*)
    echo "EXTRA_ARGS sets $flag, which the comparison's protocol fixes (benchmarks/comparison_protocol.py): the" \
      "sweep would never count such a run as done. Run that probe with the runner itself." >&2
    exit 2 ;;
  esac
done

# The settings a finished run must have to count as done (runs with other settings are kept and reported
# apart): the sweep's steps, checkpoints and rollouts per checkpoint, Diffusion Policy's sampler
# (DIFFUSION_INFERENCE_STEPS) and the comparison's protocol (benchmarks/comparison_protocol.py: every method's
# learning rate, batch and widths, DP's input normalisation; insertion: the config's horizons, the samplers,
# the demonstrations, the evaluation), the reports' rule.
BUDGET_STEPS=${STEPS:-$("$PYTHON" -c 'import json, sys; print(json.load(open(sys.argv[1]))["steps"])' "$MODE_CONFIG")}

done_run() {  # $1 variant (mode or noise), $2 method, $3 seed: a finished result file with these settings?
  local f
  for f in "$OUT/$TASK/$1/$2/seed$3_"*.json; do
    [ -e "$f" ] || continue
    case "$f" in *.partial.json) continue ;; esac
    # the comparison's protocol (benchmarks/comparison_protocol.py), the reports' rule
    "$CHECK_PYTHON" benchmarks/comparison_protocol.py "$f" --config "$MODE_CONFIG" --steps "$BUDGET_STEPS" \
      --checkpoints "$CHECKPOINTS" --episodes "$EPISODES" --diffusion-steps "${DIFFUSION_INFERENCE_STEPS:-none}" \
      ${BATCH_SIZE:+--batch-size "$BATCH_SIZE"} && return 0
  done
  return 1
}

for seed in $SEEDS; do
  for variant in $VARIANTS; do
    for method in $METHODS; do
      if done_run "$variant" "$method" "$seed"; then
        echo "[sweep] skip $TASK $variant $method seed $seed: result exists" >&2
        continue
      fi
      extra=()
      if [ "$method" = diffusion ] && [ -n "${DIFFUSION_INFERENCE_STEPS:-}" ]; then
        extra=(--diffusion-inference-steps "$DIFFUSION_INFERENCE_STEPS")
      fi
      case "$TASK" in pusht) where=(--mode "$variant") ;; *) where=(--noise "$variant") ;; esac
      echo "[sweep] $(date -u +%FT%TZ) $TASK $variant $method seed $seed" >&2
      "$PYTHON" "$RUNNER" --method "$method" --seed "$seed" "${where[@]}" "${ARGS[@]}" "${extra[@]}"
    done
  done
done

if [ "${REPORT:-1}" = 1 ]; then
  "$PYTHON" benchmarks/report.py --results "$OUT"
fi
