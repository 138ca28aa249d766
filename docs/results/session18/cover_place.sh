#!/usr/bin/env bash
# cover_place.py on 50 Cover-and-Stack episodes from seed 9000, the built-in model served with
# no flags (K = 4) or with the flags given: usage [PORT=…] [N=…] cover_place.sh [serve flags…]
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
. docs/results/session18/serve.sh
PORT=${PORT:-52700}
start_server $PORT runs/s18/serve-cp-$PORT.log "$@"
python docs/results/diagnostics/cover_place.py 127.0.0.1:$PORT ${N:-50} --seed 9000
