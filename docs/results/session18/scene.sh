#!/usr/bin/env bash
# Session 18: scene stage from random init, one tower config; usage: scene.sh NAME INIT STEPS SEED
set -euo pipefail
cd "$(dirname "$0")/../../.."
mkdir -p runs/s18
NAME=$1 INIT=$2 STEPS=$3 SEED=${4:-30}
D=runs/data/s18
/usr/bin/time -v target/release/hamlet train scene --init "$INIT" --data $D/cover-noisy,$D/cover-approach \
  --out runs/s18/$NAME --gripper-offsets 0.1 --lr 1e-3 --seed "$SEED" --steps "$STEPS" \
  --checkpoint-every 1000 --keep-checkpoints --threads 1 --no-progress
