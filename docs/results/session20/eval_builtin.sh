#!/usr/bin/env bash
# usage: eval_builtin.sh PORT SEED: `hamlet serve` with no flags (the built-in model), 50 trials
# per task; writes runs/s20/eval-builtin-SEED.{txt,json}
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s20 && . .venv/bin/activate
. docs/results/session18/serve.sh
PORT=$1 SEED=$2
start_server $PORT runs/s20/serve-builtin-$SEED.log
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task all --trials 50 --seed $SEED --no-progress --json runs/s20/eval-builtin-$SEED.json > runs/s20/eval-builtin-$SEED.txt 2>&1
tail -n 8 runs/s20/eval-builtin-$SEED.txt
