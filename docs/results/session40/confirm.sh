#!/usr/bin/env bash
# Session 40: a candidate that scored at least 49 on seed 5000 on seeds 9000 and 13000, one lane
# per seed, served like the built-in model (f16, K = 4, zero noise), 50 trials per task; results
# in runs/s19/eval-<RUN><STEP>-<TASKS>-SEED.{txt,json}. Usage: confirm.sh RUN RUN_DIR STEP
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUN=${1:?usage: confirm.sh RUN RUN_DIR STEP} DIR=${2:?} STEP=${3:?}
printf '%s\n' "9000 51521" "13000 51522" | RUN=$RUN DIR=$DIR STEP=$STEP xargs -P 2 -L 1 bash -c \
  'docs/results/session24/eval_f16.sh $RUN $DIR $STEP "$1" "$0" PickPlaceTwice,CoverAndStack,SwapCubes'
