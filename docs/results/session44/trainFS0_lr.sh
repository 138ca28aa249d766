#!/usr/bin/env bash
# Session 44: FS0 (the state always given) at a higher learning rate. FSM and FS0 (3000 steps at
# lr 3e-5) left the policy's response to the state where the built-in model's is (~0.5 % of the
# expert's in x, y): does a stronger fine-tune teach it to steer by the state?
# Usage: [THREADS=N] trainFS0_lr.sh LR NAME  → runs/s44/NAME
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=runs/s44/$2 STATE_DROPOUT=0 LR=$1 exec bash docs/results/session42/trainFS.sh
