#!/usr/bin/env bash
# Session 38: does the stem tower's better cube reading (session 34) reach the carry?
# cover_place.py (seed 9000, 50 episodes, K = 4, zero noise) on the built-in model and on the
# stem-tower policies' best checkpoints, two lanes; results in runs/s19/cp-NAME.txt.
# Usage: cover_place.sh [NAME=CKPT ...]  (default: builtin, LS step 8000, MLE)
set -euo pipefail
cd "$(dirname "$0")/../../.."
ARGS=${@:-builtin=- LS8000=runs/s34/LS-f16/step-8000 MLE=runs/s38/MLE}
i=0
for PAIR in $ARGS; do
  NAME=${PAIR%%=*} CK=${PAIR#*=}
  FLAGS="--actions-per-call 4 --noise-scale 0"; [ "$CK" = - ] || FLAGS="--checkpoint $CK $FLAGS"
  echo "$NAME $((52710 + i)) $FLAGS"; i=$((i + 1))
done | xargs -P 2 -L 1 bash -c 'PORT=$1 SERVE_FLAGS="${*:2}" docs/results/session19/cp.sh $0'
for PAIR in $ARGS; do echo "== ${PAIR%%=*}"; tail -n 25 runs/s19/cp-${PAIR%%=*}.txt; done
