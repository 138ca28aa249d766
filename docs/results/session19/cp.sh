#!/usr/bin/env bash
# cover_place.py, the built-in model with no flags: usage cp.sh NAME [cover_place flags…]
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
PORT=${PORT:-52700}
start_server $PORT runs/s19/serve-cp-$PORT.log ${SERVE_FLAGS:-}
name=$1; shift
python docs/results/diagnostics/cover_place.py 127.0.0.1:$PORT ${N:-50} --seed 9000 "$@" > runs/s19/cp-$name.txt
