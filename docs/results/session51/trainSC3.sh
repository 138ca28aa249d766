#!/usr/bin/env bash
# Session 51: the built-in model's (S1r's) memory and action head trained on the backbone of its third
# scene schedule (third_scene.sh's step 10000, which reads the cube 0.014 / 0.010 against
# 0.016 / 0.011). Served untrained on it (swap_backbone.py) the built-in model scores 27.3 on
# seed 5000 (62.7 on its own backbone): the head must learn the new features. FTt's data and
# settings (session49/trainFT.sh t: the cut Pick-and-Place sets, --state-dropout 0, lead weight
# 4:3, 3000 steps) from that swap, at lr 1e-4 (FTH's: the features moved), seed 31; the new
# backbone fills a feature cache of its own (~9 GB, ~45 min on two threads).
# Usage: [THREADS=2] trainSC3.sh   → runs/s51/FSC3 (+ .log), then its step 3000 as f16 in runs/s51/FSC3-f16
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session42/fs_common.sh
TRIM=0,0,0,0,0,0,0,0,0,16,16,16,16,16,16,16,16,16
SWAP=runs/s51/S1r-SC3 INIT=runs/s51/S1r-SC3-f32 OUT=runs/s51/FSC3
[ -f $SWAP/model.safetensors ] || .venv/bin/python docs/results/session51/swap_backbone.py src/model/builtin runs/s51/SC3/step-010000 $SWAP
[ -f $INIT/model.safetensors ] || target/release/hamlet model convert $SWAP --out $INIT --dtype f32 > /dev/null
[ -d $OUT/step-003000 ] || target/release/hamlet train hamlet --init $INIT --data "$FS_DATA" --trim-end $TRIM \
  --out $OUT --history 8 --state-dropout 0 --lead-weight 4:3 --lr 1e-4 --warmup-ratio 0.05 --seed 31 --steps 3000 \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress \
  $([ -f $OUT/trainer_state.json ] && echo --resume) >> $OUT.log 2>&1
[ -f $OUT-f16/model.safetensors ] || target/release/hamlet model convert $OUT/step-003000 --out $OUT-f16 --dtype f16 > /dev/null
echo "trainSC3.sh done $(date -u +%FT%TZ); screen: docs/results/session49/confirm.sh FSC3 $OUT-f16 5000 9000"
