#!/usr/bin/env bash
# P: Z's command (session21/trainZ.sh: init 4708c91, the same data, seed 23, --lead-weight 4:3,
# --state-dropout 0.3) with the memory probe: a linear read-out of the memory's current-step
# output trained to the scene target (scene vector, gripper state, every object's offset from
# the gripper clipped to ±0.15), weighing W in the loss. Usage: trainP.sh W OUT [extra args];
# W = 0 is Z's command itself (no probe), the same-machine control.
# Session 25 ran W = 0.3 (runs/s25/P3) and W = 1 (runs/s25/P10) side by side, then W = 3
# (runs/s25/P30) and W = 0 (runs/s25/Z), with THREADS=1 (--threads 1) each.
set -euo pipefail
W=${1:?usage: trainP.sh W OUT [extra args]}; OUT=${2:?usage: trainP.sh W OUT [extra args]}; shift 2
cd "$(dirname "$0")/../../.."
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
[ -d runs/s19/model-4708c91 ] || { echo "needs runs/s19/model-4708c91 and the data: run docs/results/session23/demos.sh, then dagger.sh" >&2; exit 1; }
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* runs/data/s21/pm/* | paste -sd,)
mkdir -p "$(dirname "$OUT")"
PROBE=(--memory-probe "$W" --gripper-offsets 0.15); [ "$W" = 0 ] && PROBE=()
exec target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA \
  --out "$OUT" --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
  "${PROBE[@]}" \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"
