#!/usr/bin/env bash
# Session 44: FS0 at lr 1e-4 (`FS0H`) and 3e-4 (`FS0X`) side by side (one thread each, the
# feature cache warm from FSM), then each screened on seed 5000 with state_sensitivity.py and
# ready_approach.py, as chain.sh does. Usage: chain_lr.sh  → runs/s44/chain_lr.log
set -euo pipefail
cd "$(dirname "$0")/../../.."
H=docs/results
THREADS=1 bash $H/session44/trainFS0_lr.sh 1e-4 FS0H > runs/s44/FS0H.log 2>&1 &
A=$!
THREADS=1 bash $H/session44/trainFS0_lr.sh 3e-4 FS0X > runs/s44/FS0X.log 2>&1 &
B=$!
wait $A && wait $B
check() {  # RUN PORT
  LANES=2 bash $H/session38/screen_run.sh "$1" runs/s44/$1 "$2" 3000
  bash $H/session43/sensitivity.sh $(($2 + 5)) "$1" runs/s44/$1-f16/step-3000
  bash $H/session41/ready.sh "$1" runs/s44/$1-f16/step-3000 $(($2 + 6))
  echo "$1 checked $(date)"
}
check FS0H 53300
check FS0X 53400
