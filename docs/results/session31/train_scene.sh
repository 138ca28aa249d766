#!/usr/bin/env bash
# Session 31: the scene stage (vision pretraining) from a fresh init on all of runs/data/s19
# (Z's demonstrations, noisy demonstrations, DAgger rounds 1-3 and place-miss sets: 629k frames,
# 3000 episodes), to compare vision towers at an equal budget with scene_probe.py.
# Usage: [INIT=CKPT] [LR=1e-3] [SEED=0] [STEPS=6000] [EVERY=2000] [THREADS=1] train_scene.sh OUT CONFIG [extra args]
#   CONFIG: `tiny` or a config.json; with INIT, CONFIG is ignored (the init's config is used) and
#   the init's target normalization kept (--keep-stats): a second schedule on the same data.
set -euo pipefail
OUT=${1:?usage: train_scene.sh OUT CONFIG}; CONFIG=${2:?usage: train_scene.sh OUT CONFIG}; shift 2
cd "$(dirname "$0")/../../.."
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
DATA=$(ls -d runs/data/s19/clean/* runs/data/s19/noisy/* runs/data/s19/r1/* runs/data/s19/r2/* runs/data/s19/r3/* runs/data/s19/pm/* | paste -sd,)
mkdir -p "$(dirname "$OUT")"
if [ -n "${INIT:-}" ]; then FROM=(--init "$INIT" --keep-stats); else FROM=(--config "$CONFIG"); fi
exec target/release/hamlet train scene "${FROM[@]}" --data "$DATA" --out "$OUT" \
  --lr "${LR:-1e-3}" --warmup-ratio 0.05 --seed "${SEED:-0}" --steps "${STEPS:-6000}" \
  --threads "${THREADS:-1}" --checkpoint-every "${EVERY:-2000}" --keep-checkpoints --no-progress "$@"
