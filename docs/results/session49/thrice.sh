#!/usr/bin/env bash
# Session 49: Pick-and-Place Thrice on seed 5000 (50 trials, f16, K = 4, zero noise) for the
# session's candidates, two lanes: the settle steps were in every Thrice set the built-in
# model's fine-tuned half saw, and the built-in model completes Thrice in 4 % (its parent 38 %).
# Usage: thrice.sh NAME=DIR … (DIR an f16 checkpoint directory) → runs/s19/eval-NAME1-PickPlaceThrice-5000.*
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
P=55700
for A in "$@"; do echo "${A%%=*} ${A#*=} $P"; P=$((P + 1)); done | xargs -P 2 -L 1 bash -c \
  '[ -f runs/s19/eval-${0}1-PickPlaceThrice-5000.json ] || SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh ${0}1-PickPlaceThrice $1 $2 5000 PickPlaceThrice > /dev/null'
for A in "$@"; do
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); print(sys.argv[2], json.dumps(r)[:300])' \
    runs/s19/eval-${A%%=*}1-PickPlaceThrice-5000.json ${A%%=*}
done
