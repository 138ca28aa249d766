#!/usr/bin/env bash
# Session 32's chain with session 34's stem tower, resumable stage by stage (a stage whose last
# checkpoint is there is skipped; a killed one is continued with --resume):
#   1. Z's data (session23/demos.sh, dagger.sh; markers runs/data/s19/.demos-done, .dagger-done);
#   2. ST2, ST2b: the 2-pixel-stem tower's two scene schedules (session34/tower.sh, second.sh);
#   3. BS: the single-frame base on the frozen ST2b step-10000 tower, Z's data (session31/base.sh);
#   4. HS: HAMLET (T = 8) from BS on Z's data with Z's loss, lr 5e-4, 10,000 steps, as session 32's
#      H8 but without TCL: TCL trains backbone.moment_tokens, which would make this stage fill a
#      second feature cache (1818 s in session 33); BS's cache is reused;
#   5. LS: HS step 10000 with L's second schedule (session28/trainL.sh --stop-at 8000, as L8);
#   6. the screen of HS step 10000 and LS steps 6000 / 8000 on seed 5000 (session30/screen.sh).
# Usage: chain.sh   (each stage logs to runs/s34/NAME.log)
set -euo pipefail
cd "$(dirname "$0")/../../.."
S34=docs/results/session34
D=runs/data/s19
log() { echo "$* $(date -u +%FT%TZ)"; }
resume() { [ -f "$1/trainer_state.json" ] && echo --resume || true; }
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
mkdir -p runs/s34

[ -f $D/.demos-done ] || { bash docs/results/session23/demos.sh; touch $D/.demos-done; log "demonstrations done"; }
[ -f $D/.dagger-done ] || { bash docs/results/session23/dagger.sh; touch $D/.dagger-done; log "dagger done"; }

[ -d runs/s34/ST2/step-006000 ] || { bash $S34/tower.sh ST2 $S34/tiny-p8m2-stem2.json; log "ST2 done"; }
[ -d runs/s34/ST2b/step-010000 ] || { bash $S34/second.sh ST2b runs/s34/ST2/step-006000; log "ST2b done"; }
[ -d runs/s34/BS/step-016000 ] || {
  THREADS=2 bash docs/results/session31/base.sh runs/s34/ST2b/step-010000 runs/s34/BS $(resume runs/s34/BS) >> runs/s34/BS.log 2>&1; log "BS done"; }

. docs/results/session26/z_data.sh
[ -d runs/s34/HS/step-010000 ] || {
  target/release/hamlet train hamlet --init runs/s34/BS/step-016000 --data "$(echo "$Z_DIRS" | paste -sd,)" \
    --out runs/s34/HS --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 5e-4 --warmup-ratio 0.05 \
    --seed 32 --steps 10000 --cache-dtype f16 --feature-cache runs/fc --checkpoint-every 2000 \
    --keep-checkpoints --threads 2 --no-progress $(resume runs/s34/HS) >> runs/s34/HS.log 2>&1; log "HS done"; }
[ -d runs/s34/LS/step-008000 ] || {
  INIT=runs/s34/HS/step-010000 bash docs/results/session28/trainL.sh runs/s34/LS --stop-at 8000 \
    $(resume runs/s34/LS) >> runs/s34/LS.log 2>&1; log "LS done"; }

. .venv/bin/activate
bash docs/results/session30/screen.sh HS runs/s34/HS 51340 10000
bash docs/results/session30/screen.sh LS runs/s34/LS 51341 6000 8000
log "chain done"
