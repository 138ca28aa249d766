#!/usr/bin/env bash
# The DAgger rounds of session19/regen.sh again (same driving models, seeds, flags), the three
# rounds side by side instead of one after another; each round's server has its own port.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
D=runs/data/s19
for c in cbc5325 4708c91 d621e2a; do
  mkdir -p runs/s19/model-$c
  for f in config.json model.safetensors stats.json tokenizer.json; do git show $c:src/model/builtin/$f > runs/s19/model-$c/$f; done
done
round() {  # round NAME MODEL SEED PORT (a subshell, so that each has its own server and trap)
  ( . docs/results/session18/serve.sh
    start_server $4 runs/s19/serve-$1.log --checkpoint runs/s19/model-$2
    for T in PickPlaceTwice CoverAndStack SwapCubes PickPlaceThrice; do
      python -m hamlet_client.dagger --server 127.0.0.1:$4 --task $T --episodes 100 --seed $3 --out $D/$1/$T --beta 0.3 --correct-radius 0.12 --quiet --overwrite
    done
    echo $1 done $(date) )
}
round r1 cbc5325 190000 52810 &
round r2 4708c91 200000 52811 &
round r3 d621e2a 210000 52812 &
wait
