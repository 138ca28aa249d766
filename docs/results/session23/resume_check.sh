#!/usr/bin/env bash
# Resume against uninterrupted training on the real data: Z's command (session21/trainZ.sh)
# stopped at step HALF, resumed to step 2×HALF, and compared byte for byte with determinism.sh's
# uninterrupted run (runs/s23/det-a, which must have been run with STEPS = 2×HALF; default HALF 15).
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s23
HALF=${1:-15}
rm -rf runs/s23/det-r
OUT=runs/s23/det-r docs/results/session21/trainZ.sh --stop-at $HALF 2>&1 | grep -v INFO
OUT=runs/s23/det-r docs/results/session21/trainZ.sh --stop-at $((2 * HALF)) --resume 2>&1 | grep -v INFO
if cmp runs/s23/det-a/model.safetensors runs/s23/det-r/model.safetensors; then
  echo "stopped at $HALF and resumed to $((2 * HALF)): identical to the uninterrupted run"
else
  echo "stopped at $HALF and resumed to $((2 * HALF)): differs from the uninterrupted run"
fi
