#!/usr/bin/env bash
# Session 38: what happens after the cover? trace_events.py on Cover-and-Stack (50 episodes from
# seed 9000, K = 4, zero noise, every episode's events) for the built-in model and `LS` step
# 8000, two lanes; results in runs/s19/te-NAME.txt.
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session18/serve.sh
run() {
  local name=$1 port=$2; shift 2
  ( start_server $port runs/s19/serve-te-$name.log --actions-per-call 4 --noise-scale 0 "$@"
    python docs/results/diagnostics/trace_events.py 127.0.0.1:$port CoverAndStack 50 --seed 9000 --verbose > runs/s19/te-$name.txt )
}
run builtin 52730 &
run LS8000 52731 --checkpoint runs/s34/LS-f16/step-8000 &
wait
for n in builtin LS8000; do echo "== $n"; tail -n 12 runs/s19/te-$n.txt; done
