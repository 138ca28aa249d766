#!/usr/bin/env bash
# Session 49: a DAgger round on Cover-and-Stack alone, driven by session 44's built-in model
# (SOUP0, from git: soup0.sh; served with its own settings: K = 4, zero noise). Cover-and-Stack's failures are the blind final
# approach of both releases (session 46: the carried cup hides the cube in both cameras a median
# 9 steps before the release); the scripted demonstrations fly that approach from the true pose
# on a straight line, so no demonstration shows a carry that is off course while the target is
# hidden, and how to come back from it. Here the policy flies, the feedback expert
# (hamlet_sim.reactive, which knows the true pose) executes 30 % of the chunks and labels every
# state (session 19's and 39's flags). Session 39's round 4 spread the same over four tasks
# (Cover 200 of 450 episodes) and was trained on without the weight mean that made SOUP0.
# Two lanes, one server each: seeds 240000… and 240150…, 150 episodes per lane.
# Usage: dagger_cover.sh → runs/data/s49/r5/CoverAndStack-{a,b} (+ .done)
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s49 && . .venv/bin/activate
D=runs/data/s49/r5
. docs/results/session49/soup0.sh
make_soup0
lane() {
  local name=$1 port=$2 seed=$3
  . docs/results/session18/serve.sh
  start_server $port runs/s49/serve-r5$name.log --checkpoint $SOUP0_F16
  python -m hamlet_client.dagger --server 127.0.0.1:$port --task CoverAndStack --episodes ${EPISODES:-150} \
    --seed $seed --out $D/CoverAndStack-$name --beta 0.3 --correct-radius 0.12 --quiet --overwrite
  echo "lane $name done $(date -u +%H:%M:%S)"
}
(lane a 54900 240000) &
(lane b 54910 240150) &
wait
[ -f $D/CoverAndStack-a/meta/info.json ] && [ -f $D/CoverAndStack-b/meta/info.json ] && touch $D/.done
