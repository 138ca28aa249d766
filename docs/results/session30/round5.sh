#!/usr/bin/env bash
# DAgger round 5 (runs/data/s19 numbering: rounds 1-3 are session23/dagger.sh's, round 4 is
# session27/round4.sh's Cover-only round): the built-in model served with no flags (4 actions
# per call, zero start noise) drives 100 episodes of every task, the feedback expert labels every
# frame (the flags of rounds 1-4: --beta 0.3 --correct-radius 0.12). The last round on all four
# tasks was driven by session 12's model; this one holds the states today's policy visits.
# Two lanes side by side, each with its own server. Usage: round5.sh
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s30 && . .venv/bin/activate
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
lane() {  # lane PORT SEED TASK…
  ( . docs/results/session18/serve.sh
    local port=$1 seed=$2; shift 2
    start_server $port runs/s30/serve-r5-$port.log
    for T in "$@"; do
      python -m hamlet_client.dagger --server 127.0.0.1:$port --task $T --episodes 100 --seed $seed \
        --out runs/data/s30/r5/$T --beta 0.3 --correct-radius 0.12 --quiet --overwrite
      echo "$T done $(date)"
    done )
}
lane 52830 410000 PickPlaceTwice CoverAndStack &
lane 52831 410000 SwapCubes PickPlaceThrice &
wait
echo round 5 done $(date)
