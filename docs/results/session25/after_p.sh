#!/usr/bin/env bash
# Waits for the two memory-probe runs (trainP.sh 0.3 runs/s25/P3, trainP.sh 1 runs/s25/P10, both
# --stop-at 8000) to stop, then evaluates each one's step 8000 at seed 5000 side by side (f16,
# K = 4, zero noise, 50 trials per task: session24/eval_f16.sh).
set -euo pipefail
cd "$(dirname "$0")/../../.."
while pgrep -f "hamlet train hamlet --init runs/s19/model-4708c91" > /dev/null; do sleep 20; done
for r in P3 P10; do [ -d runs/s25/$r/step-008000 ] || { echo "$r has no step-008000 checkpoint" >&2; exit 1; }; done
echo "training done $(date)"
docs/results/session24/eval_f16.sh P3 runs/s25/P3 8000 53200 5000 &
docs/results/session24/eval_f16.sh P10 runs/s25/P10 8000 53210 5000 &
wait
echo "evaluations done $(date)"
