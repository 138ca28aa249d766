#!/usr/bin/env bash
# Session 44: where the new built-in model loses Pick-and-Place Thrice (4 % full, against the
# previous model's 38–40 %): trace_events.py on 30 Thrice episodes from seed 9000, served with no
# flags. Usage: trace_thrice.sh  → runs/s44/trace-thrice.txt
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session18/serve.sh
start_server 53990 runs/s44/serve-trace.log
python docs/results/diagnostics/trace_events.py 127.0.0.1:53990 PickPlaceThrice 30 --seed 9000 > runs/s44/trace-thrice.txt
