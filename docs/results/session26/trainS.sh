#!/usr/bin/env bash
# S: Z's command (session21/trainZ.sh, as session25/trainP.sh 0 runs it: init 4708c91, the same
# data, seed 23, --lead-weight 4:3, --state-dropout 0.3, 10000-step schedule) with the history
# window's spacing changed: T frames STRIDE steps apart instead of 8 frames 16 apart.
# Usage: trainS.sh T STRIDE OUT [extra args]. Session 26 ran T = 28 / STRIDE = 4
# (runs/s26/S4: 108 steps back, Z's 8 × 16 reach 112) and T = 15 / STRIDE = 8 (runs/s26/S8:
# 112 steps back) side by side with THREADS=1 and --stop-at 8000.
set -euo pipefail
T=${1:?usage: trainS.sh T STRIDE OUT [extra args]}; STRIDE=${2:?usage}; OUT=${3:?usage}; shift 3
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -d runs/s19/model-4708c91 ] || { echo "needs runs/s19/model-4708c91 (docs/results/session23/demos.sh)" >&2; exit 1; }
DATA=$(echo "$Z_DIRS" | paste -sd,)
mkdir -p "$(dirname "$OUT")"
exec target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data "$DATA" \
  --out "$OUT" --history "$T" --history-stride "$STRIDE" --state-dropout 0.3 --lead-weight 4:3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"
