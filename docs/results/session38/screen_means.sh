#!/usr/bin/env bash
# Session 38: weight means ("model soups") of the stem tower's second-schedule checkpoints,
# screened on seed 5000 as every candidate is (50 trials per task, f16, K = 4, zero noise; two
# lanes). The runs share the base `BS` step 16000: `LS` and `LSE` (EMA 0.999) from `HS` step 10000,
# `LT` from `HT` (HS's command after TCL). A finished evaluation is skipped.
# Usage: screen_means.sh [NAME ...]   (default: all four below)
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
declare -A PARTS=(
  [MLT]="runs/s34/LS/step-008000 runs/s37/LT/step-008000"
  [MLE]="runs/s34/LS/step-008000 runs/s36/LSE/step-008000"
  [MLC]="runs/s34/LS/step-008000 runs/s34/LS/step-010000 runs/s34/LS/step-012000"
  [MLA]="runs/s34/LS/step-008000 runs/s36/LSE/step-008000 runs/s37/LT/step-008000"
)
mkdir -p runs/s38
for NAME in ${@:-MLT MLE MLC MLA}; do
  OUT=runs/s38/$NAME
  [ -f "$OUT/model.safetensors" ] || python docs/results/average_checkpoints.py ${PARTS[$NAME]} "$OUT" > /dev/null
  printf '%s\n' "CoverAndStack 51381" "PickPlaceTwice 51382" "SwapCubes 51383" | NAME=$NAME xargs -P 2 -L 1 bash -c \
    '[ -f runs/s19/eval-${NAME}0-$0-5000.json ] || SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh ${NAME}0-$0 runs/s38/$NAME "$1" 5000 "$0" > /dev/null'
  python3 docs/results/session36/summary.py $NAME:0
done
