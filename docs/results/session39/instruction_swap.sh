#!/usr/bin/env bash
# Session 39: instruction_swap.py, 10 Twice episodes from seed 6000 as session 29 ran it: does the
# policy read the instruction where only the instruction tells Twice from Thrice?
# Usage: instruction_swap.sh [NAME CKPT [PORT]]   (default: builtin, `hamlet serve` with no model
# flags; session 39 also ran `old runs/s39/old-builtin` after old_builtin.sh)
# -> runs/s39/iswap-NAME.txt
set -euo pipefail
cd "$(dirname "$0")/../../.."
NAME=${1:-builtin} CK=${2:-} PORT=${3:-51296}
mkdir -p runs/s39 && . .venv/bin/activate && . docs/results/session18/serve.sh
start_server $PORT runs/s39/serve-$NAME-instruction.log ${CK:+--checkpoint $CK}
python -u docs/results/diagnostics/instruction_swap.py 127.0.0.1:$PORT 10 --seed 6000 > runs/s39/iswap-$NAME.txt 2>&1
cat runs/s39/iswap-$NAME.txt
