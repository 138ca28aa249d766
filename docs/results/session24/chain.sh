#!/usr/bin/env bash
# Session 24: waits for the data (session23/dagger.sh), then trains the single-frame baseline F
# to step 8000 (filling the feature cache; about an hour). after_f.sh evaluates it.
set -euo pipefail
cd "$(dirname "$0")/../../.."
while ! grep -q "^r1 done" runs/dagger.log || ! grep -q "^r2 done" runs/dagger.log || ! grep -q "^r3 done" runs/dagger.log; do sleep 20; done
echo "F starts $(date)"
docs/results/session24/trainF.sh --stop-at 8000 > runs/s24-F.log 2>&1
echo "F done $(date)"
