#!/usr/bin/env bash
# Session 23's order of work after demos.sh: the DAgger rounds (dagger.sh), then Z retrained
# (session21/trainZ.sh, fresh: its feature cache is empty on this machine) and after_z8000.sh.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s21 runs/s22
until [ "$(grep -c ' done ' runs/s23-dagger.log 2>/dev/null)" = 3 ]; do sleep 20; done
echo dagger done $(date)
nohup docs/results/session21/trainZ.sh > runs/s21/Z.log 2>&1 &
docs/results/session23/after_z8000.sh
