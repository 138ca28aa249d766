#!/usr/bin/env bash
# Session 42: `FS` = the built-in model's weights (LSM step 8000, here from its f16 files, the
# only copy on a fresh machine) trained on for a short third schedule (session 39's LSMD
# settings: 3000 steps, lr 3e-5, warm-up 5 %, cosine; the built-in model's loss and flags, as
# session28/trainL.sh) on its data with every seeded Pick-and-Place set replaced by its settled
# re-recording (session 41's record_settle_all.sh) and without the DAgger rounds r1–r3.
# The question (sessions 40–41): the built-in model loses Twice on the way back to the ready
# pose, passing 0.03–0.06 from it, mostly when the cube started on the right; its Pick-and-Place
# demonstrations end on the 0.03 circle, still moving. Do demonstrations that all end on the
# exact pose bring the return onto it? (Session 41's LSS added settled sets beside the old
# ones, so both endings were in its data.) Data: record_fs.sh.
# Usage: [THREADS=N] [OUT=DIR] [STATE_DROPOUT=P] [LR=X] [INIT=DIR] [SEED=S] [HISTORY=T] trainFS.sh [extra args]
#   (defaults runs/s42/FS, 0.3, 3e-5, the init below, seed 29, T = 8; session 45 passes INIT,
#   46 SEED and HISTORY)
set -euo pipefail
cd "$(dirname "$0")/../../.."
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
[ -f runs/data/s42/.fs-done ] || { echo "needs the data: docs/results/session42/record_fs.sh" >&2; exit 1; }
. docs/results/session42/fs_common.sh
# The init is session 38's built-in model (`LSM` step 8000) unless INIT says otherwise.
INIT=${INIT:-$LSM_F32}
[ "$INIT" != "$LSM_F32" ] || make_lsm_f32
DATA=$FS_DATA
# session28/trainL.sh's command (it checks for Z's DAgger rounds, which this mix leaves out)
exec target/release/hamlet train hamlet --init $INIT --data "$DATA" \
  --out "${OUT:-runs/s42/FS}" --history "${HISTORY:-8}" --state-dropout "${STATE_DROPOUT:-0.3}" --lead-weight 4:3 --lr "${LR:-3e-5}" --warmup-ratio 0.05 --seed "${SEED:-29}" --steps 3000 \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"
