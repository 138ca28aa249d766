#!/usr/bin/env bash
# Session 36: does an exponential moving average of the weights (`hamlet train --ema-decay`,
# new) lift session 28's second schedule? `LS` (session 35's chain: HS step 10000 trained on with
# session28/trainL.sh --stop-at 8000) against `LSE`, the same command with --ema-decay 0.999:
# same init, data, loss, seed (29) and schedule, so the batches, the noise and the stepped
# weights are the same; only what the checkpoints hold differs.
# Then both runs' steps 6000 and 8000 are screened on seed 5000 (50 trials per task, served
# f16 at K = 4 with zero noise, as the built-in model): one evaluation per (checkpoint, task),
# two at a time. Resumable: a finished stage is skipped, a killed training continues.
# Usage: chain.sh   (waits for a running LS first; logs in runs/s36/)
set -euo pipefail
cd "$(dirname "$0")/../../.."
log() { echo "$* $(date -u +%FT%TZ)"; }
resume() { [ -f "$1/trainer_state.json" ] && echo --resume || true; }
mkdir -p runs/s36
while pgrep -f -- "--out runs/s34/LS " >/dev/null; do sleep 30; done
[ -d runs/s34/LS/step-008000 ] || {
  INIT=runs/s34/HS/step-010000 bash docs/results/session28/trainL.sh runs/s34/LS --stop-at 8000 \
    $(resume runs/s34/LS) >> runs/s34/LS.log 2>&1; log "LS done"; }
[ -d runs/s36/LSE/step-008000 ] || {
  INIT=runs/s34/HS/step-010000 bash docs/results/session28/trainL.sh runs/s36/LSE --stop-at 8000 \
    --ema-decay 0.999 $(resume runs/s36/LSE) >> runs/s36/LSE.log 2>&1; log "LSE done"; }

JOBS=()
PORT=51360
for STEP in 8000 6000; do
  for RUN in LS:runs/s34/LS LSE:runs/s36/LSE; do
    NAME=${RUN%%:*} DIR=${RUN#*:}
    F16=$DIR-f16/step-$STEP
    [ -f "$F16/model.safetensors" ] || target/release/hamlet model convert \
      "$DIR/step-$(printf %06d "$STEP")" --out "$F16" --dtype f16
    for TASK in CoverAndStack PickPlaceTwice SwapCubes; do
      JOBS+=("$NAME $DIR $STEP $PORT 5000 $TASK"); PORT=$((PORT + 1))
    done
  done
done
. .venv/bin/activate
printf '%s\n' "${JOBS[@]}" | xargs -P 2 -L 1 bash -c \
  '[ -f runs/s19/eval-$0$2-$5-$4.json ] || docs/results/session24/eval_f16.sh "$0" "$1" "$2" "$3" "$4" "$5" > /dev/null' 
log "screen done"
python3 docs/results/session36/summary.py
