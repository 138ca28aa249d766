#!/usr/bin/env bash
# Session 44: a weight mean from soups.sh (already f16) on more seeds, served like the built-in
# model (K = 4, zero noise), 50 trials per task, two lanes; results in
# runs/s19/eval-<NAME>1-<TASK>-<SEED>.{txt,json}. Usage: confirm_soup.sh NAME SEED...
set -euo pipefail
cd "$(dirname "$0")/../../.."
NAME=${1:?usage: confirm_soup.sh NAME SEED...}; shift
P=53600
for SEED in "$@"; do for T in CoverAndStack PickPlaceTwice SwapCubes; do
  echo "$SEED $T $P"; P=$((P + 1))
done; done | NAME=$NAME xargs -P 2 -L 1 bash -c '[ -f runs/s19/eval-${NAME}1-$1-$0.json ] || \
  SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh ${NAME}1-$1 runs/s44/$NAME $2 $0 $1 > /dev/null'
for SEED in "$@"; do python3 docs/results/session36/summary.py "$NAME:1" --seed "$SEED" | tail -n 1 | sed "s/^/seed $SEED: /"; done
