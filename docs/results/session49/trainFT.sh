#!/usr/bin/env bash
# Session 49: fine-tunes of session 44's built-in model (SOUP0, f32, from git: soup0.sh) with session 44's FS0 settings
# (session42/trainFS.sh: session 42's data, --state-dropout 0, 3000 steps, lr 3e-5, seed 29),
# as FS0 was of LSM before SOUP0 = ½ LSM + ½ FS0 gained on every seed. Variants (one thread
# each, two side by side):
#   FTp  FS0's data as it is: the control, and the half of the next mean
#   FTt  the same with the 16 settle steps cut off every Pick-and-Place episode (--trim-end):
#        session 41's settled sets are the built-in model's parent's Pick-and-Place sets with 16
#        steps recorded after the success (onto the exact ready pose, then still); cut, they are
#        those sets frame for frame. Every fine-tune on the settled sets stopped short of the
#        ready pose and lost Twice (16–26 % full); the fine-tunes of session 39 on the unsettled
#        ones kept it (LSMD 66–84 %).
#   FTd  FTt plus dagger_cover.sh's Cover-and-Stack round, each of its two sets three times per
#        pass (--data-repeat), so the round is ~15 % of the samples instead of ~5 %
#   FTL  FTt's data and settings from the built-in model's parent LSM (session 38, step 8000)
#        instead: FS0 as it would have been without the settle steps, for a mean with LSM as
#        SOUP0 was made
#   FTH  FTt at lr 1e-4 (session 44's FS0H: on the settled sets it reached Cover-and-Stack's best
#        full success, 24 %, and lost Twice, 2 %)
#   FTS  FTt's data and settings from S1t (= ½ built-in model + ½ FTt, soup.sh), the next round
#        of fine-tune-and-mean
#   FTc  (session 50) FTt with the five Cover-and-Stack sets twice per pass (--data-repeat, as
#        session 46's FS0C2 on the settled sets, whose mean had the best Cover full success and
#        lost Twice to the settle steps)
#   FTw  (session 50) FTt with a stronger lead weight, --lead-weight 4:8 instead of 4:3 (the 4
#        actions per call that are executed weigh 8 times the 12 that are not)
#   FTm  (session 51) FTt with the mixed memory window of sessions 47–48, --history-recent 4,8,12
#        (the 8 spaced entries plus the frames 4, 8 and 12 steps back): MR was that window on the
#        settled sets, whose every fine-tune lost Twice and needed the mean with its parent,
#        which cannot read the new slots; on the cut sets a fine-tune stands alone
#   FTj  (session 52) FTt with the three Cover-and-Stack sets the scripted expert drives alone
#        (clean, noisy, grasp-miss) replaced by session52/record_cj.sh's: the same episodes with
#        the covering cup put down up to 0.02 per axis off the cube and the stack on that cup
#   FTo  (session 52) FTt plus session52/record_mo.sh's two Cover-and-Stack sets, whose every grasp
#        first descends open beside its cup and then moves onto it (where the built-in model's
#        episodes that never grasp a cup sit)
#   FTO  (session 52) FTo with those two sets three times per pass (--data-repeat): more of the
#        same recovery, to see whether the first grasps it saves grow with it
#   FTs  (session 53) FTt with the five Cover-and-Stack sets (clean, noisy, place-miss a and b,
#        grasp-miss) replaced by session53/record_so.sh's: the same episodes with each cup's carry
#        stopping 0.15 short of its place, in view of it, and waiting there before the last move
#   FTsH (session 53) FTs at lr 1e-4 (FTs at 3e-5 never stopped short in closed loop)
#        FTs and FTsH read runs/data/s53/so, recorded by commit e4abac7's expert (no stand-off in
#        the carries whose waypoint lay within 0.15 of the place); with SO=runs/data/s53/soN
#        (record_so.sh's OUT: so2 the fixed expert's, so3 with WAIT=10) they are written to
#        FTsN / FTsNH
# SEED (default 29) is the training seed; another one is written to runs/s49/FT<V>-s<SEED>.
# Usage: [THREADS=N] [SEED=S] trainFT.sh p|t|d|L|H|S|c|w|m|j|o|O|s|sH → runs/s49/FT{p,t,d,L,H,S,c,w,m,j,o,O,s,sH} (+ .log)
set -euo pipefail
cd "$(dirname "$0")/../../.."
V=${1:?usage: trainFT.sh p|t|d|L|H|S|c|w|m|j|o|O|s|sH}
. docs/results/session42/fs_common.sh
. docs/results/session49/soup0.sh
make_soup0
INIT=$SOUP0_F32
DATA=$FS_DATA
# FS_DATA: 9 Cover-and-Stack / Swap Cubes directories, then the 9 settled Pick-and-Place ones
TRIM=0,0,0,0,0,0,0,0,0,16,16,16,16,16,16,16,16,16
[ "$(echo "$FS_DATA" | tr , '\n' | grep -c settle)" = 9 ] || { echo "trainFT.sh: FS_DATA changed; fix TRIM" >&2; exit 1; }
EXTRA=() LR=3e-5 LEAD=4:3
case $V in
  p) ;;
  t) EXTRA=(--trim-end $TRIM) ;;
  L) EXTRA=(--trim-end $TRIM); make_lsm_f32; INIT=$LSM_F32 ;;
  H) EXTRA=(--trim-end $TRIM); LR=1e-4 ;;
  S)
    EXTRA=(--trim-end $TRIM); INIT=runs/s49/S1t-f32
    [ -f $INIT/model.safetensors ] || target/release/hamlet model convert runs/s49/S1t --out $INIT --dtype f32 > /dev/null ;;
  d)
    [ -f runs/data/s49/r5/.done ] || { echo "needs the round: docs/results/session49/dagger_cover.sh" >&2; exit 1; }
    DATA=$DATA,runs/data/s49/r5/CoverAndStack-a,runs/data/s49/r5/CoverAndStack-b
    EXTRA=(--trim-end $TRIM,0,0 --data-repeat 1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,3,3) ;;
  c) EXTRA=(--trim-end $TRIM --data-repeat 2,1,2,1,2,2,1,2,1,1,1,1,1,1,1,1,1,1) ;;
  w) EXTRA=(--trim-end $TRIM); LEAD=4:8 ;;
  m) EXTRA=(--trim-end $TRIM --history-recent 4,8,12) ;;
  j)
    [ -f runs/data/s52/cj/.done ] || { echo "needs the cover-jitter sets: docs/results/session52/record_cj.sh" >&2; exit 1; }
    CJ=runs/data/s52/cj
    DATA=$(echo "$DATA" | sed "s#runs/data/s19/clean/CoverAndStack#$CJ/clean/CoverAndStack#; s#runs/data/s19/noisy/CoverAndStack#$CJ/noisy/CoverAndStack#; s#runs/data/s38/gm/CoverAndStack#$CJ/gm/CoverAndStack#")
    [ "$(echo "$DATA" | tr , '\n' | grep -c "^$CJ/")" = 3 ] || { echo "trainFT.sh: FS_DATA changed; fix variant j" >&2; exit 1; }
    EXTRA=(--trim-end $TRIM) ;;
  o|O)
    [ -f runs/data/s52/mo/.done ] || { echo "needs the miss-open sets: docs/results/session52/record_mo.sh" >&2; exit 1; }
    DATA=$DATA,runs/data/s52/mo/CoverAndStack-a,runs/data/s52/mo/CoverAndStack-b
    EXTRA=(--trim-end $TRIM,0,0)
    [ "$V" = o ] || EXTRA+=(--data-repeat 1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,3,3) ;;
  s|sH)
    SO=${SO:-runs/data/s53/so}
    [ -f $SO/.done ] || { echo "needs the stand-off sets: docs/results/session53/record_so.sh" >&2; exit 1; }
    TAG=${SO##*/so}; V=s$TAG${V#s}  # runs/data/s53/soN: s → sN, sH → sNH (FTsN, FTsNH)
    DATA=$(echo "$DATA" | sed "s#runs/data/s19/clean/CoverAndStack#$SO/clean/CoverAndStack#; s#runs/data/s19/noisy/CoverAndStack#$SO/noisy/CoverAndStack#; s#runs/data/s19/pm/a#$SO/pm/a#; s#runs/data/s19/pm/b#$SO/pm/b#; s#runs/data/s38/gm/CoverAndStack#$SO/gm/CoverAndStack#")
    [ "$(echo "$DATA" | tr , '\n' | grep -c "^$SO/")" = 5 ] || { echo "trainFT.sh: FS_DATA changed; fix variant s" >&2; exit 1; }
    EXTRA=(--trim-end $TRIM)
    [ "${V%H}" = "$V" ] || LR=1e-4 ;;
  *) echo "trainFT.sh: unknown variant $V (expected p, t, d, L, H, S, c, w, m, j, o, O, s or sH)" >&2; exit 2 ;;
esac
SEED=${SEED:-29}
OUT=runs/s49/FT$V
[ "$SEED" = 29 ] || OUT=$OUT-s$SEED
mkdir -p runs/s49
exec target/release/hamlet train hamlet --init $INIT --data "$DATA" "${EXTRA[@]}" \
  --out $OUT --history 8 --state-dropout 0 --lead-weight $LEAD --lr $LR --warmup-ratio 0.05 --seed $SEED --steps 3000 \
  --cache-dtype f16 --threads "${THREADS:-1}" --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress \
  > $OUT.log 2>&1
