#!/usr/bin/env bash
# Waits for the second pair (trainP.sh 3 runs/s25/P30 and trainP.sh 0 runs/s25/Z, both
# --stop-at 8000) to stop, then evaluates each one's step 8000 at seed 5000 side by side (f16,
# K = 4, zero noise, 50 trials per task: session24/eval_f16.sh). P30's stats.json is fixed first
# (fix_stats.py: it was trained before commit afadf62).
set -euo pipefail
cd "$(dirname "$0")/../../.."
while pgrep -f "hamlet train hamlet --init runs/s19/model-4708c91" > /dev/null; do sleep 20; done
for r in P30 Z; do [ -d runs/s25/$r/step-008000 ] || { echo "$r has no step-008000 checkpoint" >&2; exit 1; }; done
echo "training done $(date)"
target/release/hamlet model convert runs/s25/P30/step-008000 --out runs/s25/P30-f16/step-8000 --dtype f16
python3 docs/results/session25/fix_stats.py runs/s25/P30-f16/step-8000
docs/results/session24/eval_f16.sh P30 runs/s25/P30 8000 53240 5000 &
docs/results/session24/eval_f16.sh Z runs/s25/Z 8000 53250 5000 &
wait
echo "evaluations done $(date)"
