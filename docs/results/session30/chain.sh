#!/usr/bin/env bash
# Session 30 on a fresh machine: record Z's data again (session23/demos.sh, then dagger.sh),
# with round 5 (round5.sh) beside the older rounds, then train Q (trainQ.sh). Usage: chain.sh
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s30
bash docs/results/session23/demos.sh
bash docs/results/session23/dagger.sh > runs/s30/dagger.log 2>&1 &
bash docs/results/session30/round5.sh > runs/s30/round5.log 2>&1
wait
echo data done $(date)
THREADS=1 bash docs/results/session30/trainQ.sh runs/s30/Q
