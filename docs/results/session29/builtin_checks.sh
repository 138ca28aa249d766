#!/usr/bin/env bash
# usage: builtin_checks.sh twice200|instruction [PORT]: two checks of the built-in model (session
# 28's L step 8000) that session 28 left undone, against `hamlet serve` with no model flags:
#   twice200     Pick-and-Place Twice, 200 trials from seed 20000 (session 16's model: 98.5 (79.5)),
#                through session28/eval_builtin.sh -> runs/s19/eval-builtin-PickPlaceTwice200-20000.{txt,json}
#   instruction  docs/results/diagnostics/instruction_swap.py, 10 episodes from seed 6000 (does
#                it read the instruction?) -> runs/s29/iswap-builtin.txt
set -euo pipefail
cd "$(dirname "$0")/../../.."
CHECK=${1:?usage: builtin_checks.sh twice200|instruction [PORT]} PORT=${2:-51295}
case $CHECK in
  twice200) TASKS=PickPlaceTwice TRIALS=200 exec docs/results/session28/eval_builtin.sh 20000 "$PORT" ;;
  instruction)
    mkdir -p runs/s29 && . .venv/bin/activate && . docs/results/session18/serve.sh
    start_server $PORT runs/s29/serve-builtin-instruction.log
    python -u docs/results/diagnostics/instruction_swap.py 127.0.0.1:$PORT 10 --seed 6000 > runs/s29/iswap-builtin.txt 2>&1
    cat runs/s29/iswap-builtin.txt ;;
  *) echo "unknown check '$CHECK': expected twice200 or instruction" >&2; exit 2 ;;
esac
