#!/usr/bin/env bash
# Session 52: where the policies put the second cup (diagnostics/stack_place.py: EPISODES, default
# 100, from seed 9000, K = 4, zero noise), one lane per policy, two at a time; results in
# runs/s52/sp-NAME.txt, each run's summary printed at the end.
# Usage: stack_place.sh NAME=CKPT ...  ("-" is the built-in model)
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
[ $# -gt 0 ] || { echo "usage: stack_place.sh NAME=CKPT ... (CKPT - is the built-in model)" >&2; exit 2; }
mkdir -p runs/s52
i=0
for PAIR in "$@"; do
  NAME=${PAIR%%=*} CK=${PAIR#*=}
  FLAGS="--actions-per-call 4 --noise-scale 0"; [ "$CK" = - ] || FLAGS="--checkpoint $CK $FLAGS"
  echo "$NAME $((52750 + i)) $FLAGS"; i=$((i + 1))
done | EPISODES=${EPISODES:-100} xargs -P 2 -L 1 bash -c '
  . docs/results/session18/serve.sh
  start_server $1 runs/s52/serve-sp-$0.log "${@:2}"
  python docs/results/diagnostics/stack_place.py 127.0.0.1:$1 $EPISODES --seed 9000 > runs/s52/sp-$0.txt'
for PAIR in "$@"; do echo "== ${PAIR%%=*}"; grep -v "^seed " runs/s52/sp-${PAIR%%=*}.txt; done
