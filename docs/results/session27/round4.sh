#!/usr/bin/env bash
# DAgger round 4, Cover-and-Stack only: the built-in model served with no flags (4 actions per
# call, zero noise) drives 2 x 100 episodes, the feedback expert labels every frame (the flags of
# rounds 1-3: session23/dagger.sh), so the data hold the states the shipped policy fails in
# (a cup carried or lowered beside the cube). Two lanes side by side, each with its own server.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s27 && . .venv/bin/activate
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
lane() {  # lane NAME SEED PORT
  ( . docs/results/session18/serve.sh
    start_server $3 runs/s27/serve-$1.log
    python -m hamlet_client.dagger --server 127.0.0.1:$3 --task CoverAndStack --episodes 100 --seed $2 \
      --out runs/data/s27/r4/$1 --beta 0.3 --correct-radius 0.12 --quiet --overwrite
    echo $1 done $(date) )
}
lane cover-a 400000 52820 &
lane cover-b 400100 52821 &
wait
