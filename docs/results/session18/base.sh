#!/usr/bin/env bash
# Session 18: a Cover-only single-frame base on a frozen backbone; usage: base.sh NAME INIT STEPS
set -euo pipefail
cd "$(dirname "$0")/../../.."
mkdir -p runs/s18
NAME=$1 INIT=$2 STEPS=$3
D=runs/data/s18
/usr/bin/time -v target/release/hamlet train base --init "$INIT" --data $D/cover-noisy,$D/cover-approach \
  --out runs/s18/$NAME --freeze backbone. --state-dropout 0.3 --lr 1e-3 --seed 31 --steps "$STEPS" \
  --cache-dtype f16 --checkpoint-every 2000 --keep-checkpoints --threads 1 --no-progress
