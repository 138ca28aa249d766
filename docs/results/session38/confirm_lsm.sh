#!/usr/bin/env bash
# Session 38: `LSM` step 8000 (52.7 on seed 5000, above the 49 that sends a candidate on) on
# seeds 9000 and 13000, one lane per seed, served like the built-in model (f16, K = 4, zero
# noise), 50 trials per task; results in runs/s19/eval-LSM8000-<TASKS>-SEED.{txt,json}.
set -euo pipefail
cd "$(dirname "$0")/../../.."
printf '%s\n' "9000 51421" "13000 51422" | xargs -P 2 -L 1 bash -c \
  'docs/results/session24/eval_f16.sh LSM runs/s38/LSM 8000 "$1" "$0" PickPlaceTwice,CoverAndStack,SwapCubes'
