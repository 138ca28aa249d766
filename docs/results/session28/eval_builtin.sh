#!/usr/bin/env bash
# usage: [TASKS=…] [TRIALS=N] eval_builtin.sh SEED [PORT]: `hamlet serve` with no model flags (the
# built-in model as shipped; only --listen, --metrics-listen and --threads 1), TRIALS (50) trials
# of each of TASKS (all); results in runs/s19/eval-builtin-SEED.{txt,json}, or
# runs/s19/eval-builtin-<TASKS><TRIALS>-SEED.{txt,json} when either is set (e.g. TASKS=PickPlaceTwice
# TRIALS=200 -> eval-builtin-PickPlaceTwice200-SEED).
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
SEED=${1:?usage: eval_builtin.sh SEED [PORT]} PORT=${2:-51290}
NAME=builtin
[ -z "${TASKS:-}${TRIALS:-}" ] || NAME=builtin-${TASKS:-all}${TRIALS:-50}
OUT=runs/s19/eval-$NAME-$SEED
start_server $PORT runs/s19/serve-$NAME-$SEED.log
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task "${TASKS:-all}" --trials "${TRIALS:-50}" --seed $SEED --no-progress --json $OUT.json > $OUT.txt 2>&1
tail -n 8 $OUT.txt
