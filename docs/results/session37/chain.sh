#!/usr/bin/env bash
# Session 37: TCL on the stem tower. Session 35's `HS` skipped TCL so that it could reuse `BS`'s
# feature cache (TCL trains backbone.moment_tokens, which changes every cached frame); session
# 33's `H8` had TCL and ended its first schedule 18 points above `HS` (42.7 against 24.7 on
# seed 5000, though their towers differ too). This chain is `HS`/`LS` with TCL put back:
#   1. TS: TCL from BS step 16000, as session 32's T8 (300 steps, lr 1e-3, seed 32, the clean and
#      noisy demonstrations);
#   2. HT: HAMLET (T = 8) from TS step 300, `HS`'s command otherwise (fills a second feature
#      cache, ~10 GB in runs/fc);
#   3. LT: HT step 10000 with session 28's second schedule (trainL.sh --stop-at 8000, as LS);
#   4. the screen on seed 5000: HT step 10000 (while LT trains) and LT steps 6000 / 8000, one
#      evaluation per (checkpoint, task), two at a time for LT, served f16 at K = 4 with zero
#      noise as the built-in model. Rule (session 29's): 49.0 or more goes on to seeds 9000 / 13000.
# Resumable: a finished stage is skipped, a killed training continues.
# Usage: chain.sh   (logs in runs/s37/)
set -euo pipefail
cd "$(dirname "$0")/../../.."
log() { echo "$* $(date -u +%FT%TZ)"; }
resume() { [ -f "$1/trainer_state.json" ] && echo --resume || true; }
D=runs/data/s19
mkdir -p runs/s37
[ -d runs/s34/BS/step-016000 ] || { echo "needs runs/s34/BS (docs/results/session34/chain.sh)" >&2; exit 1; }

DEMOS=$(ls -d $D/clean/* $D/noisy/* | paste -sd,)
[ -d runs/s37/TS/step-000300 ] || {
  target/release/hamlet train tcl --init runs/s34/BS/step-016000 --data "$DEMOS" --out runs/s37/TS \
    --lr 1e-3 --seed 32 --steps 300 --checkpoint-every 300 --keep-checkpoints --threads 2 --no-progress \
    $(resume runs/s37/TS) >> runs/s37/TS.log 2>&1; log "TS done"; }

. docs/results/session26/z_data.sh
[ -d runs/s37/HT/step-010000 ] || {
  target/release/hamlet train hamlet --init runs/s37/TS/step-000300 --data "$(echo "$Z_DIRS" | paste -sd,)" \
    --out runs/s37/HT --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 5e-4 --warmup-ratio 0.05 \
    --seed 32 --steps 10000 --cache-dtype f16 --feature-cache runs/fc --checkpoint-every 2000 \
    --keep-checkpoints --threads 2 --no-progress $(resume runs/s37/HT) >> runs/s37/HT.log 2>&1; log "HT done"; }

. .venv/bin/activate
screen_one() {  # NAME DIR STEP PORT: the three tasks of one checkpoint, one lane
  local F16=$2-f16/step-$3
  [ -f "$F16/model.safetensors" ] || target/release/hamlet model convert \
    "$2/step-$(printf %06d "$3")" --out "$F16" --dtype f16
  for TASK in CoverAndStack PickPlaceTwice SwapCubes; do
    [ -f runs/s19/eval-$1$3-$TASK-5000.json ] || docs/results/session24/eval_f16.sh "$1" "$2" "$3" "$4" 5000 "$TASK" > /dev/null
  done
}
screen_one HT runs/s37/HT 10000 51370 &
SCREEN_HT=$!

[ -d runs/s37/LT/step-008000 ] || {
  INIT=runs/s37/HT/step-010000 bash docs/results/session28/trainL.sh runs/s37/LT --stop-at 8000 \
    $(resume runs/s37/LT) >> runs/s37/LT.log 2>&1; log "LT done"; }
wait $SCREEN_HT
screen_one LT runs/s37/LT 8000 51371 &
screen_one LT runs/s37/LT 6000 51372
wait
log "screen done"
python3 docs/results/session36/summary.py HT:10000 LT:6000 LT:8000
