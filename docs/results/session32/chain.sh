#!/usr/bin/env bash
# The whole chain after session 31's finer vision tower, resumable stage by stage, so that a
# session on a machine that kept runs/ continues where the last one was stopped (each stage
# is skipped when its last checkpoint is there, and resumed with --resume when it was killed):
#   1. Z's data: session23/demos.sh, session23/dagger.sh (markers runs/data/s19/.demos-done,
#      .dagger-done; a half-written set is recorded again);
#   2. S8, S8b: session 31's scene stages of the 8-pixel, 2×2-merged tower (same configs,
#      seeds and schedules as session 31; S8b read the cube's x to 0.020 there);
#   3. B8: the single-frame base on the frozen S8b tower, Z's data (session31/base.sh);
#   4. T8: TCL from B8 on the demonstrations, as the built-in model's step 3 (300 steps, lr 1e-3);
#   5. H8: HAMLET (T = 8) from T8 on Z's data with Z's loss (--lead-weight 4:3,
#      --state-dropout 0.3), lr 5e-4, 10,000 steps, a checkpoint every 2000;
#   6. the screen of H8's steps 6000 / 8000 / 10000 on seed 5000 (session30/screen.sh).
# Usage: chain.sh   (log lines go to stdout; each stage logs to runs/s31/NAME.log or runs/s32/)
set -euo pipefail
cd "$(dirname "$0")/../../.."
S31=docs/results/session31
D=runs/data/s19
log() { echo "$* $(date -u +%FT%TZ)"; }
# --resume when a killed run left its trainer state behind
resume() { [ -f "$1/trainer_state.json" ] && echo --resume || true; }
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
mkdir -p runs/s31 runs/s32

[ -f $D/.demos-done ] || { bash docs/results/session23/demos.sh; touch $D/.demos-done; log "demonstrations done"; }
[ -f $D/.dagger-done ] || { bash docs/results/session23/dagger.sh; touch $D/.dagger-done; log "dagger done"; }

[ -d runs/s31/S8/step-006000 ] || {
  bash $S31/train_scene.sh runs/s31/S8 $S31/tiny-p8m2.json $(resume runs/s31/S8) >> runs/s31/S8.log 2>&1; log "S8 done"; }
[ -d runs/s31/S8b/step-010000 ] || {
  INIT=runs/s31/S8/step-006000 LR=5e-4 SEED=1 STEPS=10000 EVERY=2500 THREADS=2 \
    bash $S31/train_scene.sh runs/s31/S8b - $(resume runs/s31/S8b) >> runs/s31/S8b.log 2>&1; log "S8b done"; }
[ -d runs/s31/B8/step-016000 ] || {
  THREADS=2 bash $S31/base.sh runs/s31/S8b/step-010000 runs/s31/B8 $(resume runs/s31/B8) >> runs/s31/B8.log 2>&1; log "B8 done"; }

DEMOS=$(ls -d $D/clean/* $D/noisy/* | paste -sd,)
[ -d runs/s32/T8/step-000300 ] || {
  target/release/hamlet train tcl --init runs/s31/B8/step-016000 --data "$DEMOS" --out runs/s32/T8 \
    --lr 1e-3 --seed 32 --steps 300 --checkpoint-every 300 --keep-checkpoints --threads 2 --no-progress \
    $(resume runs/s32/T8) >> runs/s32/T8.log 2>&1; log "T8 done"; }

. docs/results/session26/z_data.sh
[ -d runs/s32/H8/step-010000 ] || {
  target/release/hamlet train hamlet --init runs/s32/T8/step-000300 --data "$(echo "$Z_DIRS" | paste -sd,)" \
    --out runs/s32/H8 --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 5e-4 --warmup-ratio 0.05 \
    --seed 32 --steps 10000 --cache-dtype f16 --feature-cache runs/fc --checkpoint-every 2000 \
    --keep-checkpoints --threads 2 --no-progress $(resume runs/s32/H8) >> runs/s32/H8.log 2>&1; log "H8 done"; }

. .venv/bin/activate
bash docs/results/session30/screen.sh H8 runs/s32/H8 51320 6000 8000 10000
log "chain done"
