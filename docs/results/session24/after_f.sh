#!/usr/bin/env bash
# Waits for the single-frame run F (trainF.sh --stop-at 8000) to stop, then evaluates its step
# 8000 on seeds 5000 and 9000 side by side (f16, K = 4, zero noise, 50 trials per task).
set -euo pipefail
cd "$(dirname "$0")/../../.."
S=docs/results/session24
while pgrep -f "hamlet train base --init runs/s19/model-4708c91" > /dev/null; do sleep 20; done
[ -d runs/s24/F/step-008000 ] || { echo "F has no step-008000 checkpoint" >&2; exit 1; }
echo "F done $(date)"
$S/eval_f16.sh F runs/s24/F 8000 53100 5000 &
sleep 30  # the first conversion is written before the second job looks for it
$S/eval_f16.sh F runs/s24/F 8000 53110 9000 &
wait
echo "evaluations done $(date)"
