#!/usr/bin/env bash
# Session 38: what happens after the cover? trace_events.py on Cover-and-Stack (50 episodes from
# seed 9000, K = 4, zero noise, every episode's events), two lanes; results in
# runs/s19/te-NAME.txt, then each run's episodes counted by how far they got.
# Usage: trace_cover.sh [NAME=CKPT ...]  (default: builtin=- LS8000=runs/s34/LS-f16/step-8000;
# "-" is the built-in model)
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
ARGS=${*:-builtin=- LS8000=runs/s34/LS-f16/step-8000}
i=0
for PAIR in $ARGS; do
  NAME=${PAIR%%=*} CK=${PAIR#*=}
  FLAGS="--actions-per-call 4 --noise-scale 0"; [ "$CK" = - ] || FLAGS="--checkpoint $CK $FLAGS"
  echo "$NAME $((52730 + i)) $FLAGS"; i=$((i + 1))
done | xargs -P 2 -L 1 bash -c '
  . docs/results/session18/serve.sh
  start_server $1 runs/s19/serve-te-$0.log "${@:2}"
  python docs/results/diagnostics/trace_events.py 127.0.0.1:$1 CoverAndStack 50 --seed 9000 --verbose > runs/s19/te-$0.txt'
for PAIR in $ARGS; do
  python3 - "runs/s19/te-${PAIR%%=*}.txt" <<'PY'
import re, sys
counts = {}
for line in open(sys.argv[1]):
    if not line.startswith("seed "):
        continue
    outcome = line.split(":")[1].split()[0]
    grasps = len(re.findall(r" g\d@", line))
    if outcome == "success":
        kind = "success"
    elif grasps == 0:
        kind = "never grasps a cup"
    elif outcome == "partial":
        kind = "covered, other cup never grasped" if grasps == 1 else "covered, stack missed"
    else:
        kind = "first cover missed"
    counts[kind] = counts.get(kind, 0) + 1
print(sys.argv[1], counts)
PY
done
