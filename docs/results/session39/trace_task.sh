#!/usr/bin/env bash
# Session 39: trace_events.py on one task for several policies (50 episodes from seed 9000, K = 4,
# zero noise, every episode's events), LANES side by side (default 2); results in
# runs/s19/te-TASK-NAME.txt, the summary at each file's end.
# Usage: [LANES=N] trace_task.sh TASK NAME=CKPT ...   ("-" is the built-in model; session 39 ran
# old_builtin.sh, then trace_task.sh PickPlaceTwice old=runs/s39/old-builtin new=-)
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
TASK=${1:?usage: trace_task.sh TASK NAME=CKPT ...}; shift
i=0
for PAIR in "$@"; do
  NAME=${PAIR%%=*} CK=${PAIR#*=}
  FLAGS="--actions-per-call 4 --noise-scale 0"; [ "$CK" = - ] || FLAGS="--checkpoint $CK $FLAGS"
  echo "$TASK-$NAME $((52740 + i)) $FLAGS"; i=$((i + 1))
done | TASK=$TASK xargs -P "${LANES:-2}" -L 1 bash -c '
  . docs/results/session18/serve.sh
  start_server $1 runs/s19/serve-te-$0.log "${@:2}"
  python docs/results/diagnostics/trace_events.py 127.0.0.1:$1 $TASK 50 --seed 9000 --verbose > runs/s19/te-$0.txt'
for PAIR in "$@"; do
  echo "== ${PAIR%%=*}"; sed -n '/episodes from seed/,$p' "runs/s19/te-$TASK-${PAIR%%=*}.txt"
done
