#!/usr/bin/env bash
# K: trainL.sh (Z trained on, Z's loss, lr 1e-4) for 4000 steps on Z's Cover-and-Stack data only
# (the clean, noisy, place-miss and three DAgger rounds' Cover sets), seed 31.
# A diagnosis, not a candidate: can this model fit Cover-and-Stack when it has nothing else to
# fit? Evaluated on the layouts of its training demonstrations (eval --seed 1000, the clean
# set's) and on new ones (--seed 5000). Usage: trainK.sh OUT [extra args].
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=runs/data/s19
DATA=$(ls -d $D/clean/CoverAndStack $D/noisy/CoverAndStack $D/pm/a $D/pm/b $D/r1/CoverAndStack $D/r2/CoverAndStack $D/r3/CoverAndStack | paste -sd,)
DATA=$DATA SEED=31 STEPS=4000 exec docs/results/session28/trainL.sh "$@"
