#!/usr/bin/env bash
# Session 45: a run's checkpoint at STEP, converted to f16 and served as the built-in model is
# (K = 4, zero start noise; session24/eval_f16.sh), on all four tasks at one seed, 50 trials
# each, in two lanes; ports apart per (seed, lane base) so two calls can run at once.
# Usage: eval4.sh RUN RUN_DIR STEP SEED [PORT_BASE]
#   → runs/s19/eval-<RUN><STEP>-<TASK>-<SEED>.{txt,json}, then one summary line
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUN=$1 DIR=$2 STEP=$3 SEED=$4
P=${5:-$((54900 + SEED % 997 * 4))}
F16=$DIR-f16/step-$STEP
[ -f "$F16/model.safetensors" ] || target/release/hamlet model convert "$DIR/step-$(printf %06d "$STEP")" --out "$F16" --dtype f16 > /dev/null
printf "%s\n" "PickPlaceThrice $P" "CoverAndStack $((P + 1))" "PickPlaceTwice $((P + 2))" "SwapCubes $((P + 3))" | \
  RUN=$RUN DIR=$DIR STEP=$STEP SEED=$SEED xargs -P 2 -L 1 bash -c '[ -f runs/s19/eval-$RUN$STEP-$0-$SEED.json ] || \
  bash docs/results/session24/eval_f16.sh $RUN $DIR $STEP $1 $SEED $0 > /dev/null'
python3 docs/results/session45/summary4.py "$RUN$STEP" --seed "$SEED"
