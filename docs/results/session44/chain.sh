#!/usr/bin/env bash
# Session 44: after trainFSM.sh, in order: FS0 (trainFS0.sh, one thread, mostly cached steps)
# starts; FSM step 3000 is screened on seed 5000 (one lane beside FS0), then
# state_sensitivity.py and ready_approach.py run on it; once FS0 is done, the same for FS0 step
# 3000 (two lanes). Everything served as every candidate (f16, K = 4, zero noise).
# Usage: chain.sh  → runs/s44/chain.log, runs/s19/eval-FSM3000-*, runs/s43/sens-FSM.txt,
#        runs/s41/ready-FSM.txt (and the same for FS0)
set -euo pipefail
cd "$(dirname "$0")/../../.."
H=docs/results
while pgrep -f "train hamlet .*--out runs/s44/FSM " > /dev/null; do sleep 30; done
[ -f runs/s44/FSM/step-003000/model.safetensors ] || { echo "FSM did not reach step 3000" >&2; exit 1; }
THREADS=1 nohup bash $H/session44/trainFS0.sh > runs/s44/FS0.log 2>&1 &
FS0=$!
check() {  # RUN PORT LANES
  LANES=$3 bash $H/session38/screen_run.sh "$1" runs/s44/$1 "$2" 3000
  bash $H/session43/sensitivity.sh $(($2 + 5)) "$1" runs/s44/$1-f16/step-3000
  bash $H/session41/ready.sh "$1" runs/s44/$1-f16/step-3000 $(($2 + 6))
  echo "$1 checked $(date)"
}
check FSM 53100 1
wait $FS0 || { echo "FS0 failed: runs/s44/FS0.log" >&2; exit 1; }
check FS0 53200 2
