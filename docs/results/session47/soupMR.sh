#!/usr/bin/env bash
# Session 48: MR (trainMR.sh, step 3000) is a fine-tune of the built-in model, as FS0 was of LSM
# before SOUP0 = ½ LSM + ½ FS0 won back what FS0 alone lost (PnP Twice). SM = ½ MR + ½ the
# built-in model, MR first so the mean is served with MR's config (the 11-entry mixed window,
# K = 4); the built-in model's half has never read the three recent slots, whose weights are
# shared with every other slot (the memory's RoPE positions are slot indices). Screened on seed
# 5000 like every candidate (f16, K = 4, zero noise, 50 trials per task, two lanes).
# SB is the same mean with the built-in model first: served with its config (the plain
# 8-entry window), which MR's half was not trained on. BM is the control: the built-in model
# alone served with MR's mixed window (its config with `hamlet.history_recent` = [4, 8, 12]).
# Usage: soupMR.sh [SM|SB|BM] (default SM) → runs/s47/NAME, runs/s19/eval-NAME1-*-5000.*
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
N=${1:-SM} MR=runs/s47/MR/step-003000 B=src/model/builtin
case $N in
  SM) PARTS="$MR $B" P=54100 ;;
  SB) PARTS="$B $MR" P=54110 ;;
  BM) P=54120 ;;
  *) echo "soupMR.sh: unknown mean $N (expected SM, SB or BM)" >&2; exit 2 ;;
esac
if [ $N = BM ]; then
  mkdir -p runs/s47/BM && cp $B/model.safetensors $B/stats.json $B/tokenizer.json runs/s47/BM/
  python3 -c 'import json, sys; c = json.load(open(sys.argv[1])); c["hamlet"]["history_recent"] = [4, 8, 12]
json.dump(c, open(sys.argv[2], "w"), indent=2)' $B/config.json runs/s47/BM/config.json
elif [ ! -f runs/s47/$N/model.safetensors ]; then
  python docs/results/average_checkpoints.py $PARTS runs/s47/$N --weights 0.5,0.5
fi
printf '%s\n' "CoverAndStack $P" "PickPlaceTwice $((P + 1))" "SwapCubes $((P + 2))" | N=$N xargs -P 2 -L 1 bash -c \
  'SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh ${N}1-$0 runs/s47/$N $1 5000 $0 > /dev/null'
python3 docs/results/session36/summary.py $N:1
