#!/usr/bin/env bash
# Session 38: Cover-and-Stack's first grasp (the nearest cup) for the built-in model and `LS`
# step 8000: first_grasp.py, 50 episodes (seeds 6000…), 20 calls, K = 4, zero noise, two lanes;
# results in runs/s19/fg-NAME.txt.
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session18/serve.sh
run() {
  local name=$1 port=$2; shift 2
  ( start_server $port runs/s19/serve-fg-$name.log --actions-per-call 4 --noise-scale 0 "$@"
    python docs/results/diagnostics/first_grasp.py 127.0.0.1:$port CoverAndStack 50 --calls 20 > runs/s19/fg-$name.txt )
}
run builtin 52720 &
run LS8000 52721 --checkpoint runs/s34/LS-f16/step-8000 &
wait
for n in builtin LS8000; do echo "== $n"; tail -n 6 runs/s19/fg-$n.txt; done
