#!/usr/bin/env bash
# K: Z (runs/s25/Z) trained on for 4000 steps on Z's Cover-and-Stack data only (the clean, noisy,
# place-miss and three DAgger rounds' Cover sets), Z's loss, a third of Z's peak learning rate.
# A diagnosis, not a candidate: can this model fit Cover-and-Stack when it has nothing else to
# fit? Evaluated on the layouts of its training demonstrations (eval --seed 1000, the clean
# set's) and on new ones (--seed 5000). Usage: trainK.sh OUT [extra args].
set -euo pipefail
OUT=${1:?usage: trainK.sh OUT [extra args]}; shift
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/s25/Z/model.safetensors ] || { echo "needs runs/s25/Z (docs/results/session25/trainP.sh 0 runs/s25/Z --stop-at 8000)" >&2; exit 1; }
D=$Z_DATA_ROOT
DATA=$(ls -d $D/clean/CoverAndStack $D/noisy/CoverAndStack $D/pm/a $D/pm/b $D/r1/CoverAndStack $D/r2/CoverAndStack $D/r3/CoverAndStack | paste -sd,)
mkdir -p "$(dirname "$OUT")"
exec target/release/hamlet train hamlet --init runs/s25/Z --data "$DATA" \
  --out "$OUT" --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 1e-4 --warmup-ratio 0.05 --seed 31 --steps 4000 \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every 2000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"
