#!/usr/bin/env bash
# usage: eval_builtin.sh SEED [PORT]: `hamlet serve` with no model flags (the built-in model as
# shipped; only --listen, --metrics-listen and --threads 1), 50 trials per task; results in
# runs/s19/eval-builtin-SEED.{txt,json}.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
SEED=${1:?usage: eval_builtin.sh SEED [PORT]} PORT=${2:-51290}
start_server $PORT runs/s19/serve-builtin-$SEED.log
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task all --trials 50 --seed $SEED --no-progress --json runs/s19/eval-builtin-$SEED.json > runs/s19/eval-builtin-$SEED.txt 2>&1
tail -n 8 runs/s19/eval-builtin-$SEED.txt
