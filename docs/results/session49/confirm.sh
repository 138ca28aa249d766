#!/usr/bin/env bash
# Session 49: a candidate (an f16 checkpoint directory) on more seeds, served like the built-in
# model (K = 4, zero noise), 50 trials per task, two lanes, as session44/confirm_soup.sh did for
# SOUP0; results in runs/s19/eval-<NAME>1-<TASK>-<SEED>.{txt,json}.
# Usage: [PORT=P] confirm.sh NAME DIR SEED...
set -euo pipefail
cd "$(dirname "$0")/../../.."
NAME=${1:?usage: confirm.sh NAME DIR SEED...} DIR=${2:?}; shift 2
P=${PORT:-56000}
for SEED in "$@"; do for T in CoverAndStack PickPlaceTwice SwapCubes; do
  echo "$SEED $T $P"; P=$((P + 1))
done; done | NAME=$NAME DIR=$DIR xargs -P 2 -L 1 bash -c '[ -f runs/s19/eval-${NAME}1-$1-$0.json ] || \
  SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh ${NAME}1-$1 $DIR $2 $0 $1 > /dev/null'
for SEED in "$@"; do python3 docs/results/session36/summary.py "$NAME:1" --seed "$SEED" | tail -n 1 | sed "s/^/seed $SEED: /"; done
