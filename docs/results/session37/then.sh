#!/usr/bin/env bash
# Session 37's order once HT's training was left running on its own (chain.sh stopped, so the
# session's last hour goes to HT's screen rather than to an LT that could not finish): wait for
# HT step 10000, screen it on seed 5000 in two lanes (Cover-and-Stack in one, Twice then Swap in
# the other), then start LT as chain.sh would (resumable: `chain.sh` later skips what is done).
set -euo pipefail
cd "$(dirname "$0")/../../.."
log() { echo "$* $(date -u +%FT%TZ)"; }
until [ -f runs/s37/HT/step-010000/model.safetensors ] && ! pgrep -f -- "--out runs/s37/HT " >/dev/null; do sleep 30; done
F16=runs/s37/HT-f16/step-10000
[ -f "$F16/model.safetensors" ] || target/release/hamlet model convert runs/s37/HT/step-010000 --out "$F16" --dtype f16
. .venv/bin/activate
printf '%s\n' "CoverAndStack 51373" "PickPlaceTwice 51374" "SwapCubes 51375" | xargs -P 2 -L 1 bash -c \
  '[ -f runs/s19/eval-HT10000-$0-5000.json ] || docs/results/session24/eval_f16.sh HT runs/s37/HT 10000 "$1" 5000 "$0" > /dev/null'
log "HT screen done"
python3 docs/results/session36/summary.py HT:10000
resume() { [ -f "$1/trainer_state.json" ] && echo --resume || true; }
INIT=runs/s37/HT/step-010000 bash docs/results/session28/trainL.sh runs/s37/LT --stop-at 8000 \
  $(resume runs/s37/LT) >> runs/s37/LT.log 2>&1; log "LT done"
