#!/usr/bin/env bash
# Session 16's training data again: demonstrations (50 clean from seed 1000, 200 noisy from
# seed 4000) and DAgger rounds 1-3 (driven by cbc5325 / 4708c91 at whole chunks, d621e2a = M at
# K = 4), 100 episodes per task each, --beta 0.3 --correct-radius 0.12.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
D=runs/data/s19
# the driving models, from the commits that shipped them
for c in cbc5325 4708c91 d621e2a; do
  mkdir -p runs/s19/model-$c
  for f in config.json model.safetensors stats.json tokenizer.json; do git show $c:src/model/builtin/$f > runs/s19/model-$c/$f; done
done
TASKS="PickPlaceTwice CoverAndStack SwapCubes PickPlaceThrice"
for T in $TASKS; do
  python -m hamlet_sim.record --task $T --episodes 50 --seed 1000 --out $D/clean/$T --quiet --overwrite
  python -m hamlet_sim.record --task $T --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/$T --quiet --overwrite
done
echo demos done $(date)
round() {  # round NAME MODEL SEED PORT
  start_server $4 runs/s19/serve-$1.log --checkpoint runs/s19/model-$2
  for T in $TASKS; do
    python -m hamlet_client.dagger --server 127.0.0.1:$4 --task $T --episodes 100 --seed $3 --out $D/$1/$T --beta 0.3 --correct-radius 0.12 --quiet --overwrite
  done
  kill $SERVER; trap - EXIT
  echo $1 done $(date)
}
round r1 cbc5325 190000 52810
round r2 4708c91 200000 52811
round r3 d621e2a 210000 52812
