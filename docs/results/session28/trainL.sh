#!/usr/bin/env bash
# L: Z (runs/s25/Z, step 8000 of Z's 10000-step schedule) trained on for a second, longer
# schedule at a third of Z's peak learning rate, on Z's data with Z's loss (--lead-weight 4:3,
# --state-dropout 0.3). The question: is Z under-trained? Its 8000 steps of 16 samples are
# 0.15 passes over the 811k frames, and the built-in model fails Cover-and-Stack on the
# layouts of its own training demonstrations as often as on new ones (session 28).
# Usage: [SEED=N] [STEPS=N] [DATA=DIR,DIR…] [INIT=DIR] [LR=X] [EVERY=N] trainL.sh OUT [extra
# args] (defaults: seed 29, 12000 steps, Z's data, init runs/s25/Z, lr 1e-4, a checkpoint every
# 2000 steps); session 28 ran THREADS=1 trainL.sh runs/s28/L, then SEED=30 THREADS=1
# trainL.sh runs/s28/L2 --stop-at 8000 (trainK.sh sets DATA, SEED and STEPS).
set -euo pipefail
OUT=${1:?usage: trainL.sh OUT [extra args]}; shift
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
INIT=${INIT:-runs/s25/Z}
[ -f "$INIT/model.safetensors" ] || { echo "needs $INIT (runs/s25/Z: docs/results/session25/trainP.sh 0 runs/s25/Z --stop-at 8000)" >&2; exit 1; }
DATA=${DATA:-$(echo "$Z_DIRS" | paste -sd,)}
mkdir -p "$(dirname "$OUT")"
exec target/release/hamlet train hamlet --init "$INIT" --data "$DATA" \
  --out "$OUT" --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr "${LR:-1e-4}" --warmup-ratio 0.05 --seed "${SEED:-29}" --steps "${STEPS:-12000}" \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every "${EVERY:-2000}" --keep-checkpoints --feature-cache runs/fc --no-progress "$@"
