#!/usr/bin/env bash
# Session 31's head start on the chain after a new backbone: the single-frame base stage
# (flow matching) on a frozen scene-stage backbone, on Z's data (runs/data/s19 … s21, 811k
# frames), filling runs/fc for that backbone chunk by chunk (a killed run keeps what it filled;
# `--resume` continues the schedule).
# Usage: [STEPS=16000] [LR=1e-3] [SEED=31] base.sh BACKBONE_CKPT OUT [extra args, e.g. --resume]
set -euo pipefail
INIT=${1:?usage: base.sh BACKBONE_CKPT OUT}; OUT=${2:?usage: base.sh BACKBONE_CKPT OUT}; shift 2
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
DATA=$(echo "$Z_DIRS" | paste -sd,)
mkdir -p "$(dirname "$OUT")"
exec target/release/hamlet train base --init "$INIT" --data "$DATA" --out "$OUT" \
  --freeze backbone. --state-dropout 0.3 --lr "${LR:-1e-3}" --warmup-ratio 0.05 --seed "${SEED:-31}" \
  --steps "${STEPS:-16000}" --cache-dtype f16 --feature-cache runs/fc --checkpoint-every 2000 \
  --keep-checkpoints --threads "${THREADS:-1}" --no-progress "$@"
