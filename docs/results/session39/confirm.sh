#!/usr/bin/env bash
# Session 39: a candidate that reached the built-in model's seed-5000 level, on seeds 9000 and
# 13000 (which play no part in choosing it), one lane per seed, served like the built-in model
# (f16, K = 4, zero noise), 50 trials per task; results in runs/s19/eval-RUNSTEP-<TASKS>-SEED.*.
# Usage: confirm.sh RUN RUN_DIR STEP
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUN=${1:?usage: confirm.sh RUN RUN_DIR STEP} DIR=${2:?} STEP=${3:?}
printf '%s\n' "9000 51421" "13000 51422" | RUN=$RUN DIR=$DIR STEP=$STEP xargs -P 2 -L 1 bash -c \
  'docs/results/session24/eval_f16.sh $RUN $DIR $STEP "$1" "$0" PickPlaceTwice,CoverAndStack,SwapCubes'
